# Locomotion: the derived face graph (convex hull and rigid rolls), the structure's symmetry
# group, the step library and the A* step planner.
set(locomotion_sources
  face_graph.cc
  json.cc
  planner.cc
  step_library.cc
  symmetry.cc)
tensegrity_add_library(locomotion
  SOURCES ${locomotion_sources}
  PUBLIC_DEPS Tensegrity::formfind Tensegrity::search Tensegrity::step nlohmann_json::nlohmann_json)
