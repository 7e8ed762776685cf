# Programs a new user copies from. Built in-tree, or stand-alone against an installed toolkit:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.22)
if(NOT TARGET Tensegrity::formfind)
  project(TensegrityExamples LANGUAGES CXX)
  find_package(Tensegrity REQUIRED)
endif()
add_executable(solve_one_equilibrium solve_one_equilibrium.cc)
target_link_libraries(solve_one_equilibrium PRIVATE Tensegrity::formfind)
