cmake_minimum_required(VERSION 3.22)
project(Tensegrity VERSION 0.1.0 LANGUAGES CXX)

# ---- Options ----------------------------------------------------------------------------------
set(is_top_level OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(is_top_level ON)
endif()
option(TENSEGRITY_BUILD_TESTS "Build the GoogleTest suites" ${is_top_level})
option(TENSEGRITY_BUILD_BENCHMARKS "Build the benchmark binaries in bench/" ${is_top_level})
option(TENSEGRITY_BUILD_EXAMPLES "Build the programs in examples/" ${is_top_level})
option(TENSEGRITY_BUILD_CLI "Build the 'tensegrity' command-line program" ON)
option(TENSEGRITY_WITH_CERES "Build the Ceres equilibrium solver" ON)
option(TENSEGRITY_WITH_NLOPT "Build the NLopt search strategies" ON)
option(TENSEGRITY_WITH_IPOPT "Build the Ipopt search strategy" ON)
option(TENSEGRITY_BUILD_FUZZERS
  "Build the libFuzzer targets in tests/fuzz/ (clang only; instruments every target for coverage)" OFF)
set(TENSEGRITY_SANITIZE "" CACHE STRING
  "Sanitizers for every target, a list such as \"address;undefined\" (empty: none)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)

include(GNUInstallDirs)
include(TensegrityHelpers)

# ---- Dependencies -----------------------------------------------------------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)

# MuJoCo, for src/simulate (the physics-engine check of a step, the MJCF export) and
# bench/mujoco_benchmark.cc (a peer comparison: the same equilibria settled by a physics engine).
# ON by default when its CMake package is found (Debian: libmujoco-dev); OFF leaves out
# src/simulate (the CLI's simulate and export --format mjcf then say how to enable it) and builds
# that benchmark as a stub that says how to enable it and exits with 77 (CTest: skipped).
find_package(mujoco CONFIG QUIET)
option(TENSEGRITY_WITH_MUJOCO
       "Build src/simulate and bench/mujoco_benchmark.cc against MuJoCo (default: ON if found)"
       ${mujoco_FOUND})
if(TENSEGRITY_WITH_MUJOCO)
  if(NOT mujoco_FOUND)
    message(FATAL_ERROR "TENSEGRITY_WITH_MUJOCO is ON but MuJoCo's CMake package (mujocoConfig.cmake)"
                        " was not found: apt-get install libmujoco-dev or set mujoco_DIR, or "
                        "configure with -DTENSEGRITY_WITH_MUJOCO=OFF")
  endif()
  # Debian's libmujoco-dev 2.2.2 exports /usr/include/libqhull_r/ as an include directory without
  # shipping it, and CMake rejects a target with a missing include path: keep the ones that exist.
  get_target_property(mujoco_include_dirs mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
  set(mujoco_existing_include_dirs "")
  foreach(dir IN LISTS mujoco_include_dirs)
    if(EXISTS "${dir}")
      list(APPEND mujoco_existing_include_dirs "${dir}")
    endif()
  endforeach()
  set_target_properties(mujoco::mujoco PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${mujoco_existing_include_dirs}")
  message(STATUS "MuJoCo ${mujoco_VERSION}: src/simulate and bench/mujoco_benchmark.cc are built")
endif()

# Open MPI (Debian: libopenmpi-dev, openmpi-bin), for `tensegrity sweep` across processes and
# machines (src/study/mpi_transport.cc). ON by default when found; OFF runs a study's tasks in one
# process (threads).
find_package(MPI COMPONENTS CXX QUIET)
option(TENSEGRITY_WITH_MPI "Run studies (tensegrity sweep) over MPI (default: ON if found)"
       ${MPI_CXX_FOUND})
if(TENSEGRITY_WITH_MPI AND NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "TENSEGRITY_WITH_MPI is ON but MPI was not found: apt-get install "
                      "libopenmpi-dev openmpi-bin, or configure with -DTENSEGRITY_WITH_MPI=OFF")
endif()

# ---- Sanitizers and fuzzing instrumentation (before any target, so every target gets them) -------
if(TENSEGRITY_SANITIZE)
  list(JOIN TENSEGRITY_SANITIZE "," tensegrity_sanitizers)
  add_compile_options(-fsanitize=${tensegrity_sanitizers} -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${tensegrity_sanitizers})
endif()
if(TENSEGRITY_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TENSEGRITY_BUILD_FUZZERS needs clang (libFuzzer); configure with "
                        "-DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# ---- Libraries --------------------------------------------------------------------------------
add_subdirectory(src/formfind)
add_subdirectory(src/optim)
add_subdirectory(src/step)
add_subdirectory(src/search)
add_subdirectory(src/locomotion)
add_subdirectory(src/study)
if(TENSEGRITY_WITH_MUJOCO)
  add_subdirectory(src/simulate)
endif()
if(TENSEGRITY_BUILD_CLI)
  add_subdirectory(src/cli)
endif()

if(TENSEGRITY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TENSEGRITY_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(TENSEGRITY_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# ---- Package export ---------------------------------------------------------------------------
# One export set per module (a package component); the config file loads the requested ones.
include(CMakePackageConfigHelpers)
get_property(TENSEGRITY_MODULES GLOBAL PROPERTY TENSEGRITY_MODULES)
set(TENSEGRITY_MODULE_REQUIRES "")
foreach(module IN LISTS TENSEGRITY_MODULES)
  install(EXPORT Tensegrity_${module}Targets NAMESPACE Tensegrity::
          FILE Tensegrity_${module}Targets.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/Tensegrity)
  get_property(requires GLOBAL PROPERTY TENSEGRITY_REQUIRES_${module})
  string(APPEND TENSEGRITY_MODULE_REQUIRES "set(_tensegrity_requires_${module} \"${requires}\")\n")
endforeach()
configure_package_config_file(cmake/TensegrityConfig.cmake.in
  ${PROJECT_BINARY_DIR}/TensegrityConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/Tensegrity)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/TensegrityConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/TensegrityConfig.cmake
              ${PROJECT_BINARY_DIR}/TensegrityConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/Tensegrity)
