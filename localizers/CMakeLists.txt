# Localisers: what they share (common/) and one static library per method.
foreach(sub common cm dicor tpt)
  add_subdirectory(${sub})
endforeach()
