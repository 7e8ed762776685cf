find_package(GTest REQUIRED)
include(GoogleTest)

# One test binary per module: tests/<module>/*_test.cc, mirroring src/<module>/ file for file.
function(tensegrity_add_test_suite module)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cc)
  if(NOT sources)
    return()
  endif()
  add_executable(${module}_tests ${sources})
  target_link_libraries(${module}_tests PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  # tests/common/: helpers shared by the suites (#include "common/...").
  target_include_directories(${module}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${module}_tests PRIVATE
    TENSEGRITY_SHARED_MODELS_DIR="${TENSEGRITY_SHARED_MODELS_DIR}"
    TENSEGRITY_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  gtest_discover_tests(${module}_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

# The NTRT model files: ../shared/models/ntrt when this checkout sits beside shared/, else the
# copies under tests/data/ntrt.
if(NOT TENSEGRITY_SHARED_MODELS_DIR)
  set(TENSEGRITY_SHARED_MODELS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data/ntrt)
endif()

tensegrity_add_test_suite(formfind Tensegrity::formfind nlohmann_json::nlohmann_json)
if(TARGET Tensegrity::optim)
  tensegrity_add_test_suite(optim Tensegrity::optim Tensegrity::formfind)
endif()
if(TARGET Tensegrity::step)
  tensegrity_add_test_suite(step Tensegrity::step Tensegrity::optim Tensegrity::formfind)
endif()
if(TARGET Tensegrity::search)
  tensegrity_add_test_suite(search Tensegrity::search Tensegrity::formfind)
endif()
if(TARGET Tensegrity::locomotion)
  tensegrity_add_test_suite(locomotion Tensegrity::locomotion Tensegrity::search Tensegrity::formfind)
endif()
if(TARGET Tensegrity::study)
  tensegrity_add_test_suite(study Tensegrity::study Tensegrity::search Tensegrity::formfind)
endif()
if(TARGET Tensegrity::simulate)
  tensegrity_add_test_suite(simulate Tensegrity::simulate Tensegrity::locomotion
                            Tensegrity::formfind mujoco::mujoco)
endif()
if(TARGET tensegrity_cli)
  add_subdirectory(cli)
endif()

add_test(NAME InstalledPackage.BuildsAndRunsExamplesWithFindPackage
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer_test.sh
                 ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(InstalledPackage.BuildsAndRunsExamplesWithFindPackage PROPERTIES TIMEOUT 600)
if(TENSEGRITY_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# `tensegrity sweep` end to end: one process (resume, refusals) and mpirun -n 2 against one process.
if(TARGET tensegrity_cli AND TARGET Tensegrity::study)
  foreach(case SingleProcessResumesAndRefusesBadSpecs MpiTwoProcessesMatchOneProcess)
    add_test(NAME Sweep.${case}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/study/sweep_test.sh $<TARGET_FILE:tensegrity>
                     ${case} $<IF:$<BOOL:${TENSEGRITY_WITH_MPI}>,ON,OFF>)
    set_tests_properties(Sweep.${case} PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)
  endforeach()
endif()
