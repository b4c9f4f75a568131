add_library(alper_stereo STATIC
  cloud.cpp
  dem.cpp
  disparity.cpp
  evaluate.cpp
  options.cpp
  ortho.cpp
  pair.cpp
  products.cpp
)
alper_includes(alper_stereo PUBLIC)
target_link_libraries(alper_stereo PUBLIC alper_core PRIVATE Threads::Threads)
