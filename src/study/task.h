// Running one task of a study (a solve or a search) and its result as a JSON document.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formfind/equilibrium.h"
#include "formfind/structure.h"
#include "study/study_spec.h"

namespace tensegrity::study {

// The task kinds a spec may name ("task"), in table order: "solve" (one equilibrium solve of the
// task's model under its forces, scored) and "search" (a registered strategy with the task's seed
// and budget). A new kind (a robustness check, a simulation) is one more row in the table in
// task.cc: a name and a function from (StudyContext, TaskSpec) to TaskResult; or a caller passes
// its own TaskExecutor to RunStudy (study/study_runner.h).
std::vector<std::string> TaskKindNames();

// The outcome of one task. NaN marks a value that was not computed.
struct TaskResult {
  std::int64_t index = 0;     // task index in the study
  std::uint64_t seed = 0;     // the task's seed (TaskSpec::seed)
  std::map<std::string, double> parameters;  // the task's parameter values
  // solve: converged | invalid (rods pass through each other) | not_converged;
  // search: found | no_valid_candidate | failed; any kind: error (the task threw; see message),
  // interrupted (stopped by a signal: never written, so a resumed study reruns it).
  std::string status = "error";
  double score = std::numeric_limits<double>::quiet_NaN();  // m; the solve's or best score
  int iterations = 0;   // solve: solver iterations; search: generations / outer iterations
  int evaluations = 0;  // equilibrium solves
  double time_s = std::numeric_limits<double>::quiet_NaN();  // wall time of the task, s
  std::string message;  // one human-readable line
  nlohmann::json details = nlohmann::json::object();  // kind-specific: forces, positions, ...

  // Whether the task produced what it was asked for (converged or found).
  bool ok() const { return status == "converged" || status == "found"; }
};

// What every task of one study shares, built once per process: the base structure, the parsed
// spec and the solver built from it.
struct StudyContext {
  StudySpec spec;
  std::shared_ptr<const Structure> base;  // the spec's model before any parameter is applied
  std::shared_ptr<const EquilibriumSolver> solver;  // the spec's solver (thread-safe, shared)
  // Builds the context. Throws std::invalid_argument naming the item for a model that cannot
  // be loaded, a "forces" list of the wrong length, a rod_length parameter on a model whose rods
  // differ in length, or solver settings the solver refuses.
  static StudyContext Make(const StudySpec& spec);
};

// The structure of task `task`: the base model with the task's stiffness, rest_length,
// rod_length (start shape scaled by rod_length / base rod length), rod_mass and rod_radius.
Structure TaskStructure(const StudyContext& context, const TaskSpec& task);

// A task executor: runs the task and returns its result (never throws for a task that fails;
// status "error" then). `interrupt`, when set, asks a long task to stop (status "interrupted").
using TaskExecutor = std::function<TaskResult(const StudyContext&, const TaskSpec&,
                                              const std::atomic<bool>* interrupt)>;

// Runs `task` with the kind the spec names (TaskKindNames()). Deterministic: the result, except
// time_s, depends only on the spec and the task index.
TaskResult ExecuteTask(const StudyContext& context, const TaskSpec& task,
                       const std::atomic<bool>* interrupt = nullptr);

// The task's result file document: study hash, index, seed, parameters, status, score,
// iterations, evaluations, message, details, time_s and "complete": true (last).
nlohmann::json TaskResultJson(const TaskResult& result, const std::string& study_hash);

// Reads a result file document; nullopt unless it is complete and belongs to task `index` of the
// study with hash `study_hash`.
std::optional<TaskResult> TaskResultFromJson(const nlohmann::json& document,
                                             const std::string& study_hash, std::int64_t index);

// A double as JSON: null for NaN and infinities.
nlohmann::json JsonNumber(double value);

}  // namespace tensegrity::study
