# Executable steps: standing, reachability along the actuation ramp, tipping point, robustness,
# the landing's viability (landing_prediction.h: shared with the dynamics verification).
tensegrity_add_library(step
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/step_check.cc ${CMAKE_CURRENT_SOURCE_DIR}/json.cc
          ${CMAKE_CURRENT_SOURCE_DIR}/landing_prediction.cc
  PUBLIC_DEPS Tensegrity::formfind Tensegrity::optim
  PRIVATE_DEPS Threads::Threads)
