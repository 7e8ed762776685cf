# The one Strategy interface, the paper's Monte Carlo evolution, gradient and CMA-ES strategies,
# and the registry.
file(GLOB search_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(NOT search_sources)
  return()
endif()
set(search_deps Tensegrity::formfind Threads::Threads)
if(TARGET Tensegrity::optim)
  list(APPEND search_deps Tensegrity::optim)
endif()
set(search_private_deps)
if(TENSEGRITY_WITH_PAGMO)
  find_package(Pagmo REQUIRED)
  list(APPEND search_private_deps Pagmo::pagmo)
else()
  list(FILTER search_sources EXCLUDE REGEX "cmaes_")
endif()
tensegrity_add_library(search
  SOURCES ${search_sources}
  PUBLIC_DEPS ${search_deps}
  PRIVATE_DEPS ${search_private_deps})
target_compile_definitions(tensegrity_search PUBLIC
  $<$<BOOL:${TENSEGRITY_WITH_PAGMO}>:TENSEGRITY_WITH_PAGMO>)
