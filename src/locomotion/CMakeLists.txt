# Locomotion: the derived face graph (convex hull and rigid rolls), the structure's symmetry
# group, the step library and the A* step planner.
file(GLOB locomotion_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(NOT locomotion_sources)
  return()
endif()
tensegrity_add_library(locomotion
  SOURCES ${locomotion_sources}
  PUBLIC_DEPS Tensegrity::formfind Tensegrity::search nlohmann_json::nlohmann_json)
