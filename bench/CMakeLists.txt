# Benchmark binaries: each bench/*.cc is one executable, linked against every library built.
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
set(bench_libs Tensegrity::formfind nlohmann_json::nlohmann_json benchmark::benchmark)
foreach(lib optim step search study simulate locomotion)
  if(TARGET Tensegrity::${lib})
    list(APPEND bench_libs Tensegrity::${lib})
  endif()
endforeach()
foreach(source ${bench_sources})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${bench_libs})
  target_compile_definitions(${name} PRIVATE
    TENSEGRITY_SHARED_MODELS_DIR="${PROJECT_SOURCE_DIR}/tests/data/ntrt"
    TENSEGRITY_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
endforeach()
# The MuJoCo benchmarks: built against MuJoCo (and src/simulate, which defines
# TENSEGRITY_WITH_MUJOCO for them) when TENSEGRITY_WITH_MUJOCO is ON; otherwise the same sources
# build stubs that print how to enable it and exit with 77.
if(TENSEGRITY_WITH_MUJOCO)
  target_link_libraries(mujoco_benchmark PRIVATE mujoco::mujoco)
endif()

# Smoke runs (CTest): every benchmark binary with a tiny budget, so none of them rots.
if(TENSEGRITY_BUILD_TESTS)
  set(smoke_gbench_args --benchmark_min_time=0.01)
  foreach(source ${bench_sources})
    get_filename_component(name ${source} NAME_WE)
    if(name STREQUAL "paper_reproduction_benchmark")
      add_test(NAME BenchSmoke.${name}
               COMMAND ${name} --seeds 1 --threads 1 --generations 2 --samples 10)
    elseif(name STREQUAL "strategy_benchmark")
      add_test(NAME BenchSmoke.${name}
               COMMAND ${name} --budget 40 --seeds 1 --out ${CMAKE_CURRENT_BINARY_DIR}/strategy_smoke)
      # The answers' step checks: robustness samples and the landing under the robot's masses.
      add_test(NAME BenchSmoke.${name}_step_checks
               COMMAND ${name} --budget 40 --seeds 1 --strategies evolution --step-checks
                       --out ${CMAKE_CURRENT_BINARY_DIR}/strategy_smoke_step_checks)
      set_tests_properties(BenchSmoke.${name}_step_checks PROPERTIES TIMEOUT 120 LABELS bench_smoke)
    elseif(name STREQUAL "mujoco_benchmark")
      # Run in the build tree: MuJoCo writes MUJOCO_LOG.TXT into the working directory if a
      # message ever escapes the benchmark's handlers. 77: built without MuJoCo (skipped).
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --samples 3
               --json ${CMAKE_CURRENT_BINARY_DIR}/mujoco_smoke.json
               WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      # The model is generated from any structure of isolated rods: a prism too.
      add_test(NAME BenchSmoke.${name}_prism COMMAND ${name} --structure prism:4 --samples 2
               WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      set_tests_properties(BenchSmoke.${name} BenchSmoke.${name}_prism PROPERTIES
                           SKIP_RETURN_CODE 77 TIMEOUT 120 LABELS bench_smoke)
    elseif(name STREQUAL "robust_landscape_study")
      # One climb, one polished start with a tiny budget.
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --climbs 1 --polish 1 --budget 12
               --out ${CMAKE_CURRENT_BINARY_DIR}/robust_landscape_smoke)
    elseif(name STREQUAL "step_benchmark")
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --repeats 2 --samples 10)
    elseif(name STREQUAL "step_simulation_benchmark")
      # One zero and one tipping step, fast setting against the reference.
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --steps zero,tipping --ramp-time 0.5
               WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      set_tests_properties(BenchSmoke.${name} PROPERTIES SKIP_RETURN_CODE 77)
    elseif(name STREQUAL "grounded_statics_benchmark")
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --samples 3 --repeats 1)
    elseif(name STREQUAL "prediction_study")
      # One stiffness, one mass, the two fixed steps, short ramp.
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --masses 0.3 --stiffness 450
               --strategies none --ramp-time 0.5 --out ${CMAKE_CURRENT_BINARY_DIR}/prediction_smoke
               WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      set_tests_properties(BenchSmoke.${name} PROPERTIES SKIP_RETURN_CODE 77)
    elseif(name STREQUAL "plan_simulation_benchmark")
      # Two short plans (0.6 m: 2-3 steps each) simulated.
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --goals 2 --distance 0.6
               WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      set_tests_properties(BenchSmoke.${name} PROPERTIES SKIP_RETURN_CODE 77)
    elseif(name STREQUAL "solver_sweep_benchmark")
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --vectors 50
               --json ${CMAKE_CURRENT_BINARY_DIR}/solver_sweep_smoke.json)
    elseif(name STREQUAL "locomotion_benchmark")
      # The 3 m plans and the smallest library budget only.
      add_test(NAME BenchSmoke.${name}
               COMMAND ${name} ${smoke_gbench_args} "--benchmark_filter=Baseline|FaceGraph|Plan/3/|StepLibraryBuild/50$")
    elseif(name STREQUAL "sweep_benchmark")
      # 20 solve tasks and 4 search tasks on 1 process, 2 MPI processes (when built with MPI and
      # mpirun is found) and 2 threads.
      add_test(NAME BenchSmoke.${name} COMMAND ${name} --tasks 20 --search-tasks 4
               --json ${CMAKE_CURRENT_BINARY_DIR}/sweep_smoke.json)
    elseif(name STREQUAL "growth_benchmark")
      # The two smallest towers only.
      add_test(NAME BenchSmoke.${name}
               COMMAND ${name} ${smoke_gbench_args} "--benchmark_filter=/(2|5)$")
    else()
      add_test(NAME BenchSmoke.${name} COMMAND ${name} ${smoke_gbench_args})
    endif()
    set_tests_properties(BenchSmoke.${name} PROPERTIES TIMEOUT 120 LABELS bench_smoke)
  endforeach()
endif()
