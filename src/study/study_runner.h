// Running a whole study: every pending task once, over worker threads and (when started by an
// MPI launcher in a build with MPI) over MPI processes, then the summary.
#pragma once

#include <atomic>
#include <cstdint>
#include <iosfwd>
#include <limits>
#include <string>

#include "study/summary.h"
#include "study/task.h"

namespace tensegrity::study {

struct StudyRunOptions {
  std::string spec_path;  // the study spec file (docs/sweep.md); read by rank 0 only
  std::string out;        // the output folder (shared by every node of a cluster run)
  int threads = 1;        // worker threads per process, in [1, 1024]
  // Tasks to run in this invocation at most (the rest stay pending for a resumed run); for
  // splitting a study into shorter runs. <= 0 would run nothing: must be >= 1.
  std::int64_t max_tasks = std::numeric_limits<std::int64_t>::max();
  bool use_mpi = true;    // use MPI when this build has it and a launcher started the process
  bool quiet = false;     // no progress on stderr
  const std::atomic<bool>* interrupt = nullptr;  // set by a signal handler: stop after the
                                                 // running tasks (not owned; may be null)
  TaskExecutor executor;  // runs one task; empty: ExecuteTask (the spec's task kind)
  bool IsValid(std::string* why) const;
};

struct StudyRunReport {
  // 0: every task of the study has a result; 130: interrupted; 3: tasks remain (max_tasks).
  int exit_status = 0;
  int rank = 0;            // this process's MPI rank (0 without MPI)
  StudySummary summary;    // filled on rank 0 only
};

// Runs the study: rank 0 parses the spec (ParseStudySpec), prepares the output folder
// (ResultStore::Prepare: a changed spec is refused), lists the pending tasks and broadcasts the
// spec text and that list; every process then runs tasks, handed out in chunks by rank 0 on
// request, and writes each result file atomically; finally rank 0 reads every result file and
// writes summary.csv and summary.json (atomically) and prints the table to `out`.
// Per-task results do not depend on the number of processes or threads.
// Throws std::invalid_argument (on rank 0; other ranks return exit status 2) for a bad spec or
// options, or a study spec that differs from the one the output folder was started with;
// std::runtime_error for I/O failures.
StudyRunReport RunStudy(const StudyRunOptions& options, std::ostream& out);

}  // namespace tensegrity::study
