// The summary of a study: one row per task (parameters, status, score, iterations, time) and the
// aggregates, as a table on stdout and as summary.csv / summary.json.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "study/study_spec.h"
#include "study/task.h"

namespace tensegrity::study {

struct StudySummary {
  std::vector<std::string> parameters;  // the varied parameters, grid axes then Monte Carlo
  std::vector<TaskResult> tasks;        // the complete results, ascending by index
  std::int64_t total_tasks = 0;         // NumTasks() of the spec
  std::map<std::string, int> status_counts;  // tasks per status, "missing" for no result
  double score_min = std::numeric_limits<double>::quiet_NaN();   // m, over ok() tasks
  double score_mean = std::numeric_limits<double>::quiet_NaN();  // m, over ok() tasks
  double score_max = std::numeric_limits<double>::quiet_NaN();   // m, over ok() tasks
  std::int64_t evaluations = 0;         // equilibrium solves over all tasks
  double task_time_s = 0.0;             // sum of the tasks' own wall times, s
  // This run (not part of the study's results): what it did and how long it took.
  std::int64_t ran = 0;                 // tasks run by this invocation
  std::int64_t skipped = 0;             // tasks whose complete result was already there
  int processes = 1;                    // MPI processes (1 without MPI)
  int threads = 1;                      // worker threads per process
  // Of this run, s: from the end of MPI start-up to the summary (collecting every result).
  double wall_time_s = std::numeric_limits<double>::quiet_NaN();
  // Its phases, s, summing to wall_time_s: preparing (reading the spec, listing the folder, the
  // other ranks' contexts), running the tasks (to the last rank's last result written), and
  // collecting the results for the summary (the other ranks' rows, earlier runs' files).
  double prepare_time_s = std::numeric_limits<double>::quiet_NaN();
  double run_time_s = std::numeric_limits<double>::quiet_NaN();
  double summary_time_s = std::numeric_limits<double>::quiet_NaN();

  bool complete() const { return static_cast<std::int64_t>(tasks.size()) == total_tasks; }
};

// Builds the summary of `results` (complete results of the study `spec`, ascending by index).
StudySummary Summarize(const StudySpec& spec, std::vector<TaskResult> results);

// index, <parameters>, seed, status, score, iterations, evaluations, time_s: one line per task.
std::string SummaryCsv(const StudySummary& summary);

// {"tasks": [...rows...], "aggregates": {...}, "run": {...}}.
nlohmann::json SummaryJson(const StudySummary& summary);

// The table (first `max_rows` rows, then a line saying how many more are in summary.csv) and
// the aggregates, for stdout.
void PrintSummary(const StudySummary& summary, std::ostream& out, int max_rows = 40);

}  // namespace tensegrity::study
