# The physics-engine check: a step simulated with MuJoCo (gravity, ground and rod contact,
# tension-only cables), the statics' predictions checked against it, the shared MuJoCo model of a
# tensegrity and the MJCF export. Built only when TENSEGRITY_WITH_MUJOCO is ON (top-level
# CMakeLists.txt).
set(simulate_sources
  json.cc
  mjcf_export.cc
  mujoco_model.cc
  plan_simulation.cc
  step_simulation.cc
  step_verification.cc)
tensegrity_add_library(simulate
  SOURCES ${simulate_sources}
  PUBLIC_DEPS Tensegrity::formfind Tensegrity::optim Tensegrity::step Tensegrity::locomotion
  PRIVATE_DEPS mujoco::mujoco)
target_compile_definitions(tensegrity_simulate PUBLIC TENSEGRITY_WITH_MUJOCO)
