add_executable(alper
  alper.cpp
  bench_cm.cpp
  cmd_cm.cpp
  cmd_campaign.cpp
  cmd_check.cpp
  cmd_generate.cpp
  cmd_stereo.cpp
  cmd_localize.cpp
  cmd_regress.cpp
  cmd_slurm.cpp
  util.cpp
)
target_include_directories(alper PRIVATE ${CMAKE_SOURCE_DIR})
target_compile_definitions(alper PRIVATE ALPER_SOURCE_DIR="${ALPER_SOURCE_DIR}")
target_link_libraries(alper PRIVATE alper_core alper_stereo alper_campaign CLI11::CLI11)
target_link_libraries(alper PRIVATE alper_cm)
target_sources(alper PRIVATE bench_dicor.cpp)
target_link_libraries(alper PRIVATE alper_dicor_synthetic)
target_sources(alper PRIVATE bench_tpt.cpp)
target_link_libraries(alper PRIVATE alper_tpt)
