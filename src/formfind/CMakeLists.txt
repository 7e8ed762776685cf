# Structure model, loaders, dynamic relaxation, evaluation. Eigen and file formats only:
# this library must never need Ceres, NLopt or Ipopt.
# internal/: the dynamic-relaxation kernel and its helpers (not installed).
file(GLOB formfind_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc
     ${CMAKE_CURRENT_SOURCE_DIR}/internal/*.cc)
tensegrity_add_library(formfind
  SOURCES ${formfind_sources}
  PUBLIC_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json  # formfind/json.h exposes nlohmann::json
  PRIVATE_DEPS yaml-cpp)
