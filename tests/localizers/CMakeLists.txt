# Localiser suites: each method registers its own tests in <method>/tests.cmake
# (CTest names localizers/<name>), so adding one never edits this file.
include(${CMAKE_CURRENT_SOURCE_DIR}/common/tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/cm/tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/dicor/tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/tpt/tests.cmake)
