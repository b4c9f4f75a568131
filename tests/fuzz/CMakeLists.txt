# Hostile inputs against the real tools (docs/building.md): 500 mutated
# dataset files, scene specs and campaign configs; no crash, no hang.
find_program(ALPER_SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT ALPER_SYSTEM_PYTHON3)
  set(ALPER_SYSTEM_PYTHON3 /usr/bin/python3)
endif()
add_test(NAME fuzz/inputs
         COMMAND ${ALPER_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_inputs.py
                 --alper $<TARGET_FILE:alper> --tiny ${CMAKE_BINARY_DIR}/test-data/tiny
                 --work ${CMAKE_BINARY_DIR}/fuzz-work --count 500 --seed 1 --timeout 120)
# COST: started early, beside the other suites, not alone at the end.
set_tests_properties(fuzz/inputs PROPERTIES FIXTURES_REQUIRED tiny_dataset TIMEOUT 900 COST 1000)
