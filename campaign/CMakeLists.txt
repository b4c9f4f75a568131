add_library(alper_campaign STATIC
  config.cpp
  localize.cpp
  metrics.cpp
  noise.cpp
  regress.cpp
  runner.cpp
  study.cpp
)
alper_includes(alper_campaign PUBLIC)
target_link_libraries(alper_campaign PUBLIC alper_core alper_localizers Threads::Threads)
