# DICOR suites (CTest names localizers/dicor_*), included by tests/localizers/CMakeLists.txt.
set(_dicor ${CMAKE_CURRENT_SOURCE_DIR}/dicor)
alper_add_test(localizers dicor_preprocess_test SOURCES ${_dicor}/preprocess_test.cpp
               LIBS alper_testing)
alper_add_test(localizers dicor_options_test SOURCES ${_dicor}/options_test.cpp
               LIBS alper_dicor)
alper_add_test(localizers dicor_mosaic_test SOURCES ${_dicor}/mosaic_test.cpp
               LIBS alper_testing)
alper_add_test(localizers dicor_match_test SOURCES ${_dicor}/match_test.cpp
               LIBS alper_testing)
alper_add_test(localizers dicor_campaign_test SOURCES ${_dicor}/campaign_test.cpp
               LIBS alper_testing alper_campaign TIMEOUT 900)
alper_add_test(localizers dicor_dataset_test SOURCES ${_dicor}/dataset_test.cpp
               LIBS alper_dicor alper_test_support)
set_tests_properties(localizers/dicor_dataset_test PROPERTIES FIXTURES_REQUIRED tiny_dataset)
