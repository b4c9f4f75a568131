# Localisers: what they share (common/) and one static library per method.
foreach(sub common cm dicor tpt)
  add_subdirectory(${sub})
endforeach()

# The registry of methods (registry.h): what campaigns and the command line run.
add_library(alper_localizers STATIC registry.cpp)
alper_includes(alper_localizers PUBLIC)
target_link_libraries(alper_localizers PUBLIC alper_cm alper_dicor alper_tpt alper_localizers_common)
