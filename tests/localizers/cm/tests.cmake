# CM suites (CTest names localizers/cm_*).
set(_cm ${CMAKE_CURRENT_SOURCE_DIR}/cm)
alper_add_test(localizers cm_rock_extraction_test SOURCES ${_cm}/rock_extraction_test.cpp LIBS alper_cm)
alper_add_test(localizers cm_ground_segment_test SOURCES ${_cm}/ground_segment_test.cpp LIBS alper_cm)
alper_add_test(localizers cm_orbital_network_test SOURCES ${_cm}/orbital_network_test.cpp LIBS alper_cm)
alper_add_test(localizers cm_local_network_test SOURCES ${_cm}/local_network_test.cpp LIBS alper_cm)
alper_add_test(localizers cm_constellation_matching_test SOURCES ${_cm}/constellation_matching_test.cpp LIBS alper_cm)
alper_add_test(localizers cm_localizer_test SOURCES ${_cm}/cm_localizer_test.cpp LIBS alper_cm alper_test_support)
