# Studies: a grid or Monte Carlo over model parameters, forces or seeds, run as independent tasks
# (solves, searches) over threads and MPI processes, with one result file per task and a summary.
# mpi_transport.cc is the only file that calls MPI; without MPI the same studies run in one process.
set(study_sources
  result_store.cc
  study_runner.cc
  study_spec.cc
  summary.cc
  task.cc)
set(study_private_deps)
if(TENSEGRITY_WITH_MPI)
  list(APPEND study_private_deps MPI::MPI_CXX)
  list(APPEND study_sources mpi_transport.cc)
endif()
tensegrity_add_library(study
  SOURCES ${study_sources}
  PUBLIC_DEPS Tensegrity::search Tensegrity::optim Tensegrity::formfind nlohmann_json::nlohmann_json
              Threads::Threads
  PRIVATE_DEPS ${study_private_deps})
target_compile_definitions(tensegrity_study PRIVATE
  $<$<BOOL:${TENSEGRITY_WITH_MPI}>:TENSEGRITY_WITH_MPI>)
