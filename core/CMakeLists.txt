add_library(alper_core STATIC
  csv.cpp
  dataset.cpp
  decoy.cpp
  exr_io.cpp
  file_util.cpp
  image_io.cpp
  json_io.cpp
  parallel.cpp
  pose.cpp
  progress.cpp
  raster.cpp
  rng.cpp
  sha256.cpp
)
alper_includes(alper_core PUBLIC)
target_link_libraries(alper_core PUBLIC
  Eigen3::Eigen ${OpenCV_LIBS} OpenEXR::OpenEXR nlohmann_json::nlohmann_json
  PRIVATE OpenSSL::Crypto Threads::Threads)
target_include_directories(alper_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
