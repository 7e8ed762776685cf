// JSON serialisation of search's options and results (nlohmann::json's ADL hooks; the
// conventions of formfind/json.h), the search part of a result file (docs/results.md), and the
// library's reader of a result file, LoadSearchResult (what `tensegrity search --resume` and a
// library user of RunOptions::resume call).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "formfind/json.h"
#include "search/cmaes_strategy.h"
#include "search/ipopt_strategy.h"
#include "search/monte_carlo_evolution.h"
#include "search/candidate_evaluator.h"
#include "search/nlopt_strategy.h"
#include "search/problem.h"
#include "search/strategy.h"
#include "search/strategy_registry.h"

namespace tensegrity {

void to_json(nlohmann::json& j, EvolutionCenter value);
void from_json(const nlohmann::json& j, EvolutionCenter& value);
void to_json(nlohmann::json& j, IpoptFormulation value);
void from_json(const nlohmann::json& j, IpoptFormulation& value);
void to_json(nlohmann::json& j, SearchTermination value);
void from_json(const nlohmann::json& j, SearchTermination& value);
void to_json(nlohmann::json& j, ObjectiveKind value);
void from_json(const nlohmann::json& j, ObjectiveKind& value);

// Strategy options.
void to_json(nlohmann::json& j, const MonteCarloEvolutionOptions& options);
void from_json(const nlohmann::json& j, MonteCarloEvolutionOptions& options);
void to_json(nlohmann::json& j, const CmaesStrategyOptions& options);
void from_json(const nlohmann::json& j, CmaesStrategyOptions& options);
void to_json(nlohmann::json& j, const NloptStrategyOptions& options);
void from_json(const nlohmann::json& j, NloptStrategyOptions& options);
void to_json(nlohmann::json& j, const IpoptStrategyOptions& options);
void from_json(const nlohmann::json& j, IpoptStrategyOptions& options);
void to_json(nlohmann::json& j, const CandidateEvaluatorOptions& options);
void from_json(const nlohmann::json& j, CandidateEvaluatorOptions& options);
// {"evolution": ..., "ipopt": ..., "cmaes": ..., "nlopt": ...}.
void to_json(nlohmann::json& j, const StrategyConfig& config);
void from_json(const nlohmann::json& j, StrategyConfig& config);
// The options of strategy `name` alone ("evolution", "cmaes", "ipopt", "nlopt:<ALG>"; an empty
// object for any other name): what a result file records as strategy_options.
nlohmann::json StrategyOptionsJson(const std::string& name, const StrategyConfig& config);

// RunOptions without `resume` and `progress` (a pointer and a callback): seed, threads,
// max_evaluations, time_limit_s (null: no limit). from_json leaves resume and progress as they are.
void to_json(nlohmann::json& j, const RunOptions& options);
void from_json(const nlohmann::json& j, RunOptions& options);
// min_cable_length / max_cable_length null when unbounded (NaN).
void to_json(nlohmann::json& j, const ValidityOptions& options);
void from_json(const nlohmann::json& j, ValidityOptions& options);
// A result file's `problem`: force_min, force_max, fixed_force, actuated_cables, objective_kind,
// objective_actuator_error, the objective's support_face and target_edge, and the validity options' keys, in one flat object. Not the
// structure, solver, interrupt flag or deadline: from_json leaves those as they are.
void to_json(nlohmann::json& j, const SearchProblem& problem);
void from_json(const nlohmann::json& j, SearchProblem& problem);

// Results. GenerationLog: scores (null where not converged), valid, min, mean, failures,
// invalid, center ([] when none), best_sample, forces (every sample's decision vector).
void to_json(nlohmann::json& j, const GenerationLog& log);
void from_json(const nlohmann::json& j, GenerationLog& log);
// CandidateEvaluation, flat: the EquilibriumResult's keys, the Evaluation's keys,
// rod_clearance, and decision (the forces field: the decision vector), converged, valid,
// invalid_reason, objective_value (null: NaN), objective_distances (null entries: +infinity).
void to_json(nlohmann::json& j, const CandidateEvaluation& candidate);
void from_json(const nlohmann::json& j, CandidateEvaluation& candidate);
// SearchResult: strategy, termination, message, found and interrupted (derived, written only),
// best (null when none was found), generations, best_score_after_evaluation (null before the
// first valid score), evaluations, failures, invalid, wall_time_s, seed, threads.
void to_json(nlohmann::json& j, const SearchResult& result);
void from_json(const nlohmann::json& j, SearchResult& result);

// The search keys of a result file: the SearchResult above, with `best` completed by what needs
// the structure and problem: "forces" (the full actuation, N per cable), "face_nodes" and
// "rest_lengths" (formfind/json.h, EquilibriumRecordJson).
nlohmann::json SearchResultRecordJson(const Structure& structure, const SearchProblem& problem,
                                      const SearchResult& result);

// Reads the result file at `path` (written by `tensegrity search` / `reproduce`, or by
// SearchResultRecordJson): the returned SearchResult has everything the file records (files
// from before a key existed leave it at its default), ready for RunOptions::resume. When
// `document` is not null it receives the whole parsed file (model, solver, problem, options:
// what a resumed run must match). Throws std::runtime_error when the file cannot be read, and
// std::invalid_argument naming the file, the key path and the rule when it is not JSON or lacks
// or mistypes 'strategy' (a string), 'seed' (an unsigned integer) or 'generations' (a list, each
// with 'scores' and 'valid' of equal length), or any other key has the wrong type.
SearchResult LoadSearchResult(const std::string& path, nlohmann::json* document = nullptr);

// LoadSearchResult on JSON text; `source_name` starts every message.
SearchResult SearchResultFromJsonText(const std::string& text, const std::string& source_name,
                                      nlohmann::json* document = nullptr);

}  // namespace tensegrity
