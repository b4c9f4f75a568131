# Shared fixture: a tiny dataset rendered once per ctest run by the real
# generator (Blender), for every suite that tests on generated data. Suites
# declare `FIXTURES_REQUIRED tiny_dataset` and read ${ALPER_BINARY_DIR}/test-data/tiny.
# `alper generate` skips a dataset that is already complete and verified.
add_test(NAME fixture/tiny_dataset
         COMMAND alper generate --scene ${CMAKE_SOURCE_DIR}/scenes/tiny.json
                 --out ${CMAKE_BINARY_DIR}/test-data/tiny)
set_tests_properties(fixture/tiny_dataset PROPERTIES FIXTURES_SETUP tiny_dataset TIMEOUT 600)
add_test(NAME fixture/tiny_dataset_check
         COMMAND alper check ${CMAKE_BINARY_DIR}/test-data/tiny)
set_tests_properties(fixture/tiny_dataset_check PROPERTIES FIXTURES_REQUIRED tiny_dataset)

# Test suites mirror the modules.
foreach(module core generator stereo localizers campaign regress slurm fuzz package python)
  add_subdirectory(${module})
endforeach()
