# Test suites mirror the modules; a suite is added once its module exists.
foreach(module core generator stereo localizers campaign apps e2e)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt")
    add_subdirectory(${module})
  endif()
endforeach()
