# Shared by the localisers: the interface (localizer.h), landmarks and their
# file, uncertainty helpers, 2D rigid least-squares fitting.
add_library(alper_localizers_common STATIC
  dead_reckoning.cpp
  landmarks.cpp
  rigid2d.cpp
  uncertainty.cpp
)
alper_includes(alper_localizers_common PUBLIC)
target_link_libraries(alper_localizers_common PUBLIC alper_core nlohmann_json::nlohmann_json)
