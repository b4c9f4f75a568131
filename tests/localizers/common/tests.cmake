# Suites of localizers/common (CTest names localizers/common_*).
set(_lc ${CMAKE_CURRENT_SOURCE_DIR}/common)
alper_add_test(localizers common_rigid2d_test SOURCES ${_lc}/rigid2d_test.cpp LIBS alper_localizers_common)
alper_add_test(localizers common_landmarks_test SOURCES ${_lc}/landmarks_test.cpp LIBS alper_localizers_common alper_test_support)
