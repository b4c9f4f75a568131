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
alper_includes(alper_tpt PUBLIC)
target_link_libraries(alper_tpt PUBLIC alper_localizers_common alper_stereo alper_core)
