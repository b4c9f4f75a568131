add_library(alper_stereo_test_support STATIC synthetic_dataset.cpp)
target_link_libraries(alper_stereo_test_support PUBLIC alper_testing alper_test_support)

alper_add_test(stereo options_test SOURCES options_test.cpp LIBS alper_stereo)
alper_add_test(stereo disparity_test SOURCES disparity_test.cpp LIBS alper_stereo)
alper_add_test(stereo geometry_test SOURCES geometry_test.cpp LIBS alper_testing)
alper_add_test(stereo pair_test SOURCES pair_test.cpp LIBS alper_stereo_test_support)
add_dependencies(stereo_pair_test alper)
alper_add_test(stereo pipeline_test SOURCES pipeline_test.cpp LIBS alper_stereo_test_support)
add_dependencies(stereo_pipeline_test alper)
alper_add_test(stereo tiny_dataset_test SOURCES tiny_dataset_test.cpp LIBS alper_stereo)
set_tests_properties(stereo/tiny_dataset_test PROPERTIES FIXTURES_REQUIRED tiny_dataset)
add_test(NAME stereo/kill_resume
         COMMAND ${ALPER_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.py
                 $<TARGET_FILE:alper> ${CMAKE_BINARY_DIR}/test-data/tiny ${CMAKE_BINARY_DIR}/stereo-kill-test)
set_tests_properties(stereo/kill_resume PROPERTIES FIXTURES_REQUIRED tiny_dataset TIMEOUT 180)
