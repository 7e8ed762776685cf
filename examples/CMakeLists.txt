# Programs a new user copies from. Built in-tree (each is also run by CTest), or stand-alone
# against an installed toolkit:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.22)
if(NOT TARGET Tensegrity::formfind)
  project(TensegrityExamples LANGUAGES CXX)
  find_package(Tensegrity REQUIRED)
endif()

# Solve one equilibrium of the six-strut ball with dynamic relaxation and score it.
add_executable(solve_one_equilibrium solve_one_equilibrium.cc)
target_link_libraries(solve_one_equilibrium PRIVATE Tensegrity::formfind)

# Load an NTRT YAML robot, solve it with Newton, exact gradient of a (face, edge) distance.
add_executable(ntrt_gradients ntrt_gradients.cc)
target_link_libraries(ntrt_gradients PRIVATE Tensegrity::optim Tensegrity::formfind)
target_compile_definitions(ntrt_gradients PRIVATE
  TENSEGRITY_EXAMPLE_MODEL="${CMAKE_CURRENT_LIST_DIR}/../tests/data/ntrt/6BarSphere.yaml")

# Run a registered search strategy from C++ and read its result.
add_executable(run_strategy run_strategy.cc)
target_link_libraries(run_strategy PRIVATE Tensegrity::search Tensegrity::optim Tensegrity::formfind)

# Write a custom strategy against the Strategy interface, register it, run it by name.
add_executable(custom_strategy custom_strategy.cc)
target_link_libraries(custom_strategy PRIVATE Tensegrity::search Tensegrity::formfind)

set(examples solve_one_equilibrium ntrt_gradients run_strategy custom_strategy)
if(COMMAND add_test AND TENSEGRITY_BUILD_TESTS)
  foreach(example ${examples})
    add_test(NAME Example.${example} COMMAND ${example})
    set_tests_properties(Example.${example} PROPERTIES TIMEOUT 120)
  endforeach()
endif()
