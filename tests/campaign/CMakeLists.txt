alper_add_test(campaign noise_test SOURCES noise_test.cpp LIBS alper_campaign alper_test_support)
alper_add_test(campaign runner_test SOURCES runner_test.cpp LIBS alper_campaign alper_test_support)
add_dependencies(campaign_runner_test alper)
alper_add_test(campaign localize_test SOURCES localize_test.cpp LIBS alper_campaign alper_test_support)
alper_add_test(campaign regress_test SOURCES regress_test.cpp LIBS alper_campaign)
alper_add_test(campaign metrics_test SOURCES metrics_test.cpp LIBS alper_campaign)
alper_add_test(campaign study_config_test SOURCES study_config_test.cpp LIBS alper_campaign alper_test_support)
# `alper study run` end to end: renders two tiny cells with Blender, kills
# the study during each stage and resumes it.
add_test(NAME campaign/study
         COMMAND ${ALPER_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/study_test.py
                 $<TARGET_FILE:alper> ${CMAKE_BINARY_DIR}/study-test)
set_tests_properties(campaign/study PROPERTIES TIMEOUT 900)
