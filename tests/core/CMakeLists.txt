# Test helpers shared by suites of every module (fresh folders, a tiny dataset).
add_library(alper_test_support STATIC test_dataset.cpp)
target_link_libraries(alper_test_support PUBLIC alper_core GTest::gtest)
target_compile_definitions(alper_test_support PRIVATE ALPER_BINARY_DIR="${CMAKE_BINARY_DIR}")

alper_add_test(core pose_test SOURCES pose_test.cpp LIBS alper_core)
alper_add_test(core raster_test SOURCES raster_test.cpp LIBS alper_core)
alper_add_test(core io_test SOURCES io_test.cpp LIBS alper_test_support)
alper_add_test(core rng_test SOURCES rng_test.cpp LIBS alper_core)
alper_add_test(core stats_test SOURCES stats_test.cpp LIBS alper_core)
alper_add_test(core parallel_test SOURCES parallel_test.cpp LIBS alper_core)
alper_add_test(core dataset_test SOURCES dataset_test.cpp LIBS alper_test_support)
add_dependencies(core_dataset_test alper)
