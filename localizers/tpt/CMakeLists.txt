# TPT: operator tie-points tracked visually (paper section 3.1; docs/tpt.md).
# Needs the shared 2D rigid fit of localizers/common (alper_localizers_common).
if(NOT TARGET alper_localizers_common)
  message(STATUS "localizers/tpt: skipped, localizers/common is not in the build")
  return()
endif()
add_library(alper_tpt STATIC
  frame.cpp
  operator.cpp
  options.cpp
  tie_points.cpp
  tpt.cpp
  tracker.cpp
)
target_include_directories(alper_tpt PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(alper_tpt PUBLIC alper_localizers_common alper_stereo alper_core)
