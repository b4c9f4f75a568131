# The Python reader (python/alper) against the C++ one, on the tiny dataset
# and on a small campaign the test runs with the built `alper`.
find_program(ALPER_SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT ALPER_SYSTEM_PYTHON3)
  set(ALPER_SYSTEM_PYTHON3 /usr/bin/python3)
endif()

add_executable(python_dump_pixel dump_pixel.cpp)
target_link_libraries(python_dump_pixel PRIVATE alper_core)
# Built with the `alper` the test runs a campaign with.
add_dependencies(python_dump_pixel alper)

# conftest.py puts python/ on the import path; pytest.ini (no cache) and
# PYTHONDONTWRITEBYTECODE keep the run from writing into the source tree.
add_test(NAME python/reader
         COMMAND ${ALPER_SYSTEM_PYTHON3} -m pytest -q ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(python/reader PROPERTIES
  FIXTURES_REQUIRED tiny_dataset
  TIMEOUT 120
  ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;ALPER_REQUIRE_ALL=1;ALPER_BIN=$<TARGET_FILE:alper>;ALPER_DUMP_PIXEL=$<TARGET_FILE:python_dump_pixel>;ALPER_TINY_DATASET=${CMAKE_BINARY_DIR}/test-data/tiny")
