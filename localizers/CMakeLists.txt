# Localisers: what they share (common/) and one static library per method.
# A method is added once its folder has a CMakeLists.txt.
foreach(sub common cm dicor tpt)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt")
    add_subdirectory(${sub})
  endif()
endforeach()
