# `alper bench <name>`: the benchmarks, on the synthetic inputs of testing/.
add_library(alper_bench STATIC
  bench/bench_cm.cpp
  bench/bench_dicor.cpp
  bench/bench_stereo.cpp
  bench/bench_tpt.cpp
)
alper_includes(alper_bench PRIVATE)
target_link_libraries(alper_bench PRIVATE alper_testing alper_tpt alper_campaign CLI11::CLI11)

add_executable(alper
  alper.cpp
  cmd_cm.cpp
  cmd_campaign.cpp
  cmd_check.cpp
  cmd_generate.cpp
  cmd_stereo.cpp
  cmd_localize.cpp
  cmd_methods.cpp
  cmd_regress.cpp
  cmd_slurm.cpp
  cmd_study.cpp
  util.cpp
)
alper_includes(alper PRIVATE)
target_compile_definitions(alper PRIVATE ALPER_SOURCE_DIR="${ALPER_SOURCE_DIR}")
target_link_libraries(alper PRIVATE alper_bench alper_core alper_stereo alper_cm alper_tpt alper_campaign
                      CLI11::CLI11)
