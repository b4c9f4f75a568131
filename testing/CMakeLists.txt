# Synthetic inputs for the tests and the benchmarks, never linked into a
# production library: ray-cast stereo pairs (stereo/), CM's rock fields, DEMs
# and Monte-Carlo harness (cm/), DICOR's terrain, orthoimages and first-estimate
# runs (dicor/).
add_library(alper_testing STATIC
  cm/harness.cpp
  cm/synthetic_scene.cpp
  dicor/monte_carlo.cpp
  dicor/synthetic.cpp
  stereo/synthetic.cpp
)
alper_includes(alper_testing PUBLIC)
target_link_libraries(alper_testing PUBLIC alper_cm alper_dicor alper_stereo alper_core)
