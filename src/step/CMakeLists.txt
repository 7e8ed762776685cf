# Executable steps: standing, reachability along the actuation ramp, tipping point, robustness.
tensegrity_add_library(step
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/step_check.cc ${CMAKE_CURRENT_SOURCE_DIR}/json.cc
  PUBLIC_DEPS Tensegrity::formfind Tensegrity::optim
  PRIVATE_DEPS Threads::Threads)
