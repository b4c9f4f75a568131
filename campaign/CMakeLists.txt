add_library(alper_campaign STATIC
  config.cpp
  localize.cpp
  metrics.cpp
  noise.cpp
  regress.cpp
  runner.cpp
  study.cpp
)
target_include_directories(alper_campaign PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(alper_campaign PUBLIC alper_core alper_localizers Threads::Threads)
