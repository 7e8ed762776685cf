# Exact statics (Newton, Ceres), implicit gradients.
file(GLOB optim_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(NOT optim_sources)
  return()
endif()
set(optim_deps Tensegrity::formfind)
set(optim_private_deps)
# SuiteSparse: no CMake package on Debian; headers in /usr/include/suitesparse.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
if(TENSEGRITY_WITH_CERES)
  find_package(Ceres REQUIRED)
  list(APPEND optim_private_deps Ceres::ceres)
else()
  list(FILTER optim_sources EXCLUDE REGEX "ceres_")
endif()
tensegrity_add_library(optim
  SOURCES ${optim_sources}
  PUBLIC_DEPS ${optim_deps}
  PRIVATE_DEPS ${optim_private_deps} ${CHOLMOD_LIBRARY})
target_include_directories(tensegrity_optim PRIVATE ${CHOLMOD_INCLUDE_DIR})
target_compile_definitions(tensegrity_optim PUBLIC
  $<$<BOOL:${TENSEGRITY_WITH_CERES}>:TENSEGRITY_WITH_CERES>
)
