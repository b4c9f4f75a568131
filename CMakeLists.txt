cmake_minimum_required(VERSION 3.25)
project(alper VERSION 0.1.0 LANGUAGES CXX)

# Release unless asked otherwise: campaigns and benchmarks are meaningless at -O0.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# -O2 (not CMake's default -O3) so that callgrind instruction counts match the
# budgets stated in the issues (x86-64 -O2, no -march=native).
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "" FORCE)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(ALPER_WERROR "Treat compiler warnings as errors" OFF)
option(ALPER_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ALPER_BUILD_TESTS "Build the GoogleTest suites" ON)

add_compile_options(-Wall -Wextra)
if(ALPER_WERROR)
  add_compile_options(-Werror)
endif()
if(ALPER_SANITIZE)
  # Any undefined behaviour ends the test that hit it (no recovery).
  add_compile_options(-fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d)
find_package(OpenEXR 3.1 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)

# Where the Python generator lives, for `alper generate` (overridable at run
# time with ALPER_SOURCE_DIR).
set(ALPER_SOURCE_DIR "${CMAKE_SOURCE_DIR}")

# Headers are included as "alper/<module>/<file>.h": in the build tree through
# a link named alper to the source root, installed under include/alper/.
include(GNUInstallDirs)
set(ALPER_BUILD_INCLUDE_DIR "${CMAKE_BINARY_DIR}/include")
file(MAKE_DIRECTORY "${ALPER_BUILD_INCLUDE_DIR}")
file(CREATE_LINK "${CMAKE_SOURCE_DIR}" "${ALPER_BUILD_INCLUDE_DIR}/alper" SYMBOLIC)
function(alper_includes target scope)
  target_include_directories(${target} ${scope} $<BUILD_INTERFACE:${ALPER_BUILD_INCLUDE_DIR}>
                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
endfunction()

include(cmake/AlperTest.cmake)
if(ALPER_BUILD_TESTS)
  enable_testing()
  find_package(GTest 1.12 REQUIRED)
  add_subdirectory(tests)
endif()

# Layers, lowest first: core <- stereo <- localizers <- campaign <- apps;
# testing (synthetic inputs) serves the tests and apps' benchmarks only.
foreach(module core stereo localizers testing campaign apps)
  add_subdirectory(${module})
endforeach()

include(cmake/AlperInstall.cmake)
