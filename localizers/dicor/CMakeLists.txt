add_library(alper_dicor STATIC
  dicor.cpp
  dataset_orthos.cpp
  dicor_options_io.cpp
  local_ortho.cpp
  mosaic.cpp
  preprocess.cpp
  zncc_search.cpp
)
target_link_libraries(alper_dicor PUBLIC alper_core alper_stereo)

# Synthetic DICOR inputs (terrain, orbital and local orthoimages) for the
# tests and the benchmark; never used by the localiser.
add_library(alper_dicor_synthetic STATIC monte_carlo.cpp synthetic.cpp)
target_link_libraries(alper_dicor_synthetic PUBLIC alper_dicor)
