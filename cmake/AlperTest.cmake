# alper_add_test(<module> <name> SOURCES <files...> LIBS <targets...>)
# Builds one GoogleTest binary `<module>_<name>` and registers it with CTest as
# `<module>/<name>`, so `ctest -R <module>/` runs one module.
function(alper_add_test module name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  set(target ${module}_${name})
  add_executable(${target} ${ARG_SOURCES} ${CMAKE_SOURCE_DIR}/tests/test_main.cpp)
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} GTest::gtest)
  target_compile_definitions(${target} PRIVATE
    ALPER_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data"
    ALPER_BINARY_DIR="${CMAKE_BINARY_DIR}")
  add_test(NAME ${module}/${name} COMMAND ${target})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  set_tests_properties(${module}/${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT})
endfunction()
