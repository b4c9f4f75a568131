# Generator tests. Pure-numpy maths, then real Blender on tiny scenes.
# The top-level CMakeLists.txt adds this folder when it exists.
find_program(ALPER_SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT ALPER_SYSTEM_PYTHON3)
  set(ALPER_SYSTEM_PYTHON3 /usr/bin/python3)
endif()

add_test(NAME generator/pure
         COMMAND ${ALPER_SYSTEM_PYTHON3} -m unittest -v tests/generator/test_pure.py
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(generator/pure PROPERTIES TIMEOUT 240)

foreach(case CliErrorsTest PlaneDepthTest RockPositionTest DeterminismResumeTest KillTest)
  add_test(NAME generator/blender_${case}
           COMMAND ${ALPER_SYSTEM_PYTHON3} -m unittest -v tests.generator.test_blender.${case}
           WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(generator/blender_${case} PROPERTIES TIMEOUT 300
                       ENVIRONMENT "ALPER_TEST_TMP=${CMAKE_BINARY_DIR}/generator-test-data/${case}")
endforeach()
