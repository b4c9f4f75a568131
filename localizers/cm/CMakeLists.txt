# CM: constellation matching of rocks extracted from the rover DEM against the
# orbital landmark network (paper section 3.2; docs/cm.md).
add_library(alper_cm STATIC
  cm_localizer.cpp
  cm_options_io.cpp
  constellation_matching.cpp
  ground_segment.cpp
  local_network.cpp
  method.cpp
  orbital_network.cpp
  rock_extraction.cpp
)
alper_includes(alper_cm PUBLIC)
target_link_libraries(alper_cm PUBLIC alper_localizers_common alper_stereo alper_core)
