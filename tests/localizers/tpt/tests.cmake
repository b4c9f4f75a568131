# TPT suites (CTest names localizers/tpt_*). The data suites run on a small
# scene rendered once by the real generator (fixture/tpt_small_dataset, about
# a minute of Blender) into ${ALPER_BINARY_DIR}/test-data/tpt_small.
set(_tpt ${CMAKE_CURRENT_SOURCE_DIR}/tpt)
add_test(NAME fixture/tpt_small_dataset
         COMMAND alper generate --scene ${_tpt}/scenes/tpt_small.json
                 --out ${CMAKE_BINARY_DIR}/test-data/tpt_small)
set_tests_properties(fixture/tpt_small_dataset PROPERTIES FIXTURES_SETUP tpt_small_dataset TIMEOUT 600)

alper_add_test(localizers tpt_options_test SOURCES ${_tpt}/options_test.cpp LIBS alper_tpt)
alper_add_test(localizers tpt_tie_points_test SOURCES ${_tpt}/tie_points_test.cpp
               LIBS alper_tpt alper_test_support)
foreach(name tpt_tracker_test tpt_operator_test tpt_localizer_test)
  alper_add_test(localizers ${name} SOURCES ${_tpt}/${name}.cpp ${_tpt}/tpt_test_data.cpp
                 LIBS alper_tpt alper_test_support)
  set_tests_properties(localizers/${name} PROPERTIES FIXTURES_REQUIRED tpt_small_dataset)
endforeach()
# Monte-Carlo measurement (docs/tpt.md) with the campaign's noise model: on
# the fixture by default; on a bigger dataset with ALPER_TPT_DATASET=DIR.
alper_add_test(localizers tpt_campaign_test SOURCES ${_tpt}/tpt_campaign_test.cpp ${_tpt}/tpt_test_data.cpp
               LIBS alper_tpt alper_campaign alper_test_support TIMEOUT 900)
set_tests_properties(localizers/tpt_campaign_test PROPERTIES FIXTURES_REQUIRED tpt_small_dataset)
# The campaign engine hands its noise configuration's operator noise to TPT.
alper_add_test(localizers tpt_campaign_noise_test SOURCES ${_tpt}/tpt_campaign_noise_test.cpp
               ${_tpt}/tpt_test_data.cpp LIBS alper_tpt alper_campaign alper_test_support)
set_tests_properties(localizers/tpt_campaign_noise_test PROPERTIES FIXTURES_REQUIRED tpt_small_dataset)
add_dependencies(localizers_tpt_campaign_noise_test alper)  # its report test runs `alper report`
