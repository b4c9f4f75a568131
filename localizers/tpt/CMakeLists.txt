# TPT: operator tie-points tracked visually (paper section 3.1; docs/tpt.md).
add_library(alper_tpt STATIC
  frame.cpp
  method.cpp
  operator.cpp
  options.cpp
  tie_points.cpp
  tpt.cpp
  tracker.cpp
)
target_include_directories(alper_tpt PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(alper_tpt PUBLIC alper_localizers_common alper_stereo alper_core)
