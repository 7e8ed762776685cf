# The one Strategy interface, the paper's Monte Carlo evolution, gradient and CMA-ES strategies,
# and the registry.
set(search_sources
  candidate_evaluator.cc
  cmaes_strategy.cc
  json.cc
  monte_carlo_evolution.cc
  problem.cc
  strategy.cc
  strategy_registry.cc
  validity_constraints.cc)
set(search_deps Tensegrity::formfind Threads::Threads)
if(TARGET Tensegrity::optim)
  list(APPEND search_deps Tensegrity::optim)
endif()
if(TARGET Tensegrity::step)
  list(APPEND search_deps Tensegrity::step)
endif()
set(search_private_deps)
if(TENSEGRITY_WITH_NLOPT)
  find_package(NLopt REQUIRED)
  list(APPEND search_private_deps NLopt::nlopt)
  list(APPEND search_sources nlopt_strategy.cc)
endif()
if(TENSEGRITY_WITH_IPOPT)
  # Ipopt has no CMake package on Debian (coinor-libipopt-dev): pkg-config.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
  list(APPEND search_private_deps PkgConfig::IPOPT)
  list(APPEND search_sources ipopt_strategy.cc ipopt_simultaneous.cc)
endif()
tensegrity_add_library(search
  SOURCES ${search_sources}
  PUBLIC_DEPS ${search_deps}
  PRIVATE_DEPS ${search_private_deps})
target_compile_definitions(tensegrity_search PUBLIC
  $<$<BOOL:${TENSEGRITY_WITH_NLOPT}>:TENSEGRITY_WITH_NLOPT>
  $<$<BOOL:${TENSEGRITY_WITH_IPOPT}>:TENSEGRITY_WITH_IPOPT>)
