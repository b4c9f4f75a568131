add_library(alper_dicor STATIC
  dicor.cpp
  dataset_orthos.cpp
  dicor_options_io.cpp
  local_ortho.cpp
  method.cpp
  mosaic.cpp
  preprocess.cpp
  zncc_search.cpp
)
target_link_libraries(alper_dicor PUBLIC alper_core alper_stereo)
