# Exact statics (Newton, Ceres), implicit gradients.
set(optim_sources
  block_gauss_seidel.cc
  equilibrium_solvers.cc
  grounded_statics.cc
  implicit_gradient.cc
  json.cc
  newton_solver.cc
  rod_coordinates.cc)
set(optim_deps Tensegrity::formfind)
set(optim_private_deps)
# SuiteSparse: no CMake package on Debian; headers in /usr/include/suitesparse.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
if(TENSEGRITY_WITH_CERES)
  find_package(Ceres REQUIRED)
  list(APPEND optim_private_deps Ceres::ceres)
  list(APPEND optim_sources ceres_solver.cc)
endif()
tensegrity_add_library(optim
  SOURCES ${optim_sources}
  PUBLIC_DEPS ${optim_deps}
  PRIVATE_DEPS ${optim_private_deps} ${CHOLMOD_LIBRARY})
target_include_directories(tensegrity_optim PRIVATE ${CHOLMOD_INCLUDE_DIR})
target_compile_definitions(tensegrity_optim PUBLIC
  $<$<BOOL:${TENSEGRITY_WITH_CERES}>:TENSEGRITY_WITH_CERES>
)
