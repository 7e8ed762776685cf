#include "search/json.h"

#include <limits>
#include <stdexcept>

#include "formfind/atomic_file.h"
#include "formfind/internal/json_fields.h"
#include "step/json.h"

namespace tensegrity {

using nlohmann::json;
using internal::FieldError;
using internal::JsonNumber;
using internal::JsonNumbers;
using internal::JsonVector;
using internal::OptionalJson;
using internal::ReadEnum;
using internal::ReadField;
using internal::ReadObject;

void to_json(json& j, EvolutionCenter value) { j = ToString(value); }
void from_json(const json& j, EvolutionCenter& value) {
  ReadEnum(json{{"value", j}}, "value", &value, &EvolutionCenterFromString);
}
void to_json(json& j, IpoptFormulation value) { j = ToString(value); }
void from_json(const json& j, IpoptFormulation& value) {
  ReadEnum(json{{"value", j}}, "value", &value, &IpoptFormulationFromString);
}
void to_json(json& j, SearchTermination value) { j = ToString(value); }
void from_json(const json& j, ObjectiveKind& value) {
  ReadEnum(json{{"value", j}}, "value", &value, &ObjectiveKindFromString);
}
void to_json(json& j, ObjectiveKind value) { j = ToString(value); }
void from_json(const json& j, SearchTermination& value) {
  ReadEnum(json{{"value", j}}, "value", &value, &SearchTerminationFromString);
}

// ---------------------------------------------------------------------------------------------
// Strategy options.

void to_json(json& j, const MonteCarloEvolutionOptions& o) {
  j = {{"generations", o.generations},
       {"samples", o.samples},
       {"delta_force", JsonNumber(o.delta_force)},
       {"center", ToString(o.center)}};
}

void from_json(const json& j, MonteCarloEvolutionOptions& o) {
  internal::RequireObject(j, "evolution options");
  ReadField(j, "generations", &o.generations);
  ReadField(j, "samples", &o.samples);
  ReadField(j, "delta_force", &o.delta_force);
  ReadEnum(j, "center", &o.center, &EvolutionCenterFromString);
}

void to_json(json& j, const CmaesStrategyOptions& o) {
  j = {{"population", o.population},
       {"sigma0", JsonNumber(o.sigma0)},
       {"max_generations", o.max_generations},
       {"default_max_evaluations", o.default_max_evaluations},
       {"penalty_weight", JsonNumber(o.penalty_weight)},
       {"bounds_penalty", JsonNumber(o.bounds_penalty)},
       {"failure_value", JsonNumber(o.failure_value)},
       {"tol_x", JsonNumber(o.tol_x)},
       {"restarts", o.restarts}};
}

void from_json(const json& j, CmaesStrategyOptions& o) {
  internal::RequireObject(j, "CMA-ES options");
  ReadField(j, "population", &o.population);
  ReadField(j, "sigma0", &o.sigma0);
  ReadField(j, "max_generations", &o.max_generations);
  ReadField(j, "default_max_evaluations", &o.default_max_evaluations);
  ReadField(j, "penalty_weight", &o.penalty_weight);
  ReadField(j, "bounds_penalty", &o.bounds_penalty);
  ReadField(j, "failure_value", &o.failure_value);
  ReadField(j, "tol_x", &o.tol_x);
  ReadField(j, "restarts", &o.restarts);
}

void to_json(json& j, const NloptStrategyOptions& o) {
  json initial_starts = json::array();
  for (const Eigen::VectorXd& f : o.initial_starts) initial_starts.push_back(JsonVector(f));
  j = {{"starts", o.starts},
       {"initial_starts", std::move(initial_starts)},
       {"vertex_starts", o.vertex_starts},
       {"max_climb_steps", o.max_climb_steps},
       {"starts_per_round", o.starts_per_round},
       {"pairs_per_start", o.pairs_per_start},
       {"max_evaluations_per_run", o.max_evaluations_per_run},
       {"default_max_evaluations", o.default_max_evaluations},
       {"screening_radius", JsonNumber(o.screening_radius)},
       {"xtol_rel", JsonNumber(o.xtol_rel)},
       {"ftol_abs", JsonNumber(o.ftol_abs)},
       {"initial_step", JsonNumber(o.initial_step)},
       {"constraint_margin", JsonNumber(o.constraint_margin)},
       {"penalty_weight", JsonNumber(o.penalty_weight)},
       {"failure_value", JsonNumber(o.failure_value)},
       {"sensitivity_max_residual", JsonNumber(o.sensitivity_max_residual)}};
}

void from_json(const json& j, NloptStrategyOptions& o) {
  internal::RequireObject(j, "NLopt strategy options");
  ReadField(j, "starts", &o.starts);
  if (const auto it = j.find("initial_starts"); it != j.end()) {
    if (!it->is_array()) {
      throw FieldError("initial_starts", internal::DescribeJson(*it) + "; must be a list of force vectors");
    }
    o.initial_starts.clear();
    for (std::size_t i = 0; i < it->size(); ++i) {
      const std::string key = "initial_starts[" + std::to_string(i) + "]";
      Eigen::VectorXd f;
      ReadField(json{{key, (*it)[i]}}, key, &f);
      o.initial_starts.push_back(std::move(f));
    }
  }
  ReadField(j, "vertex_starts", &o.vertex_starts);
  ReadField(j, "max_climb_steps", &o.max_climb_steps);
  ReadField(j, "starts_per_round", &o.starts_per_round);
  ReadField(j, "pairs_per_start", &o.pairs_per_start);
  ReadField(j, "max_evaluations_per_run", &o.max_evaluations_per_run);
  ReadField(j, "default_max_evaluations", &o.default_max_evaluations);
  ReadField(j, "screening_radius", &o.screening_radius);
  ReadField(j, "xtol_rel", &o.xtol_rel);
  ReadField(j, "ftol_abs", &o.ftol_abs);
  ReadField(j, "initial_step", &o.initial_step);
  ReadField(j, "constraint_margin", &o.constraint_margin);
  ReadField(j, "penalty_weight", &o.penalty_weight);
  ReadField(j, "failure_value", &o.failure_value);
  ReadField(j, "sensitivity_max_residual", &o.sensitivity_max_residual);
}

void to_json(json& j, const IpoptStrategyOptions& o) {
  j = {{"formulation", ToString(o.formulation)},
       {"starts", o.starts},
       {"restart_until_budget", o.restart_until_budget},
       {"pairs_per_start", o.pairs_per_start},
       {"max_iterations", o.max_iterations},
       {"tolerance", JsonNumber(o.tolerance)},
       {"default_max_evaluations", o.default_max_evaluations},
       {"constraint_margin", JsonNumber(o.constraint_margin)},
       {"initial_step", JsonNumber(o.initial_step)},
       {"lbfgs_memory", o.lbfgs_memory},
       {"verify_every", o.verify_every},
       {"min_stiffness", JsonNumber(o.min_stiffness)},
       {"max_gradient_residual", JsonNumber(o.max_gradient_residual)}};
}

void from_json(const json& j, IpoptStrategyOptions& o) {
  internal::RequireObject(j, "Ipopt strategy options");
  ReadEnum(j, "formulation", &o.formulation, &IpoptFormulationFromString);
  ReadField(j, "starts", &o.starts);
  ReadField(j, "restart_until_budget", &o.restart_until_budget);
  ReadField(j, "pairs_per_start", &o.pairs_per_start);
  ReadField(j, "max_iterations", &o.max_iterations);
  ReadField(j, "tolerance", &o.tolerance);
  ReadField(j, "default_max_evaluations", &o.default_max_evaluations);
  ReadField(j, "constraint_margin", &o.constraint_margin);
  ReadField(j, "initial_step", &o.initial_step);
  ReadField(j, "lbfgs_memory", &o.lbfgs_memory);
  ReadField(j, "verify_every", &o.verify_every);
  ReadField(j, "min_stiffness", &o.min_stiffness);
  ReadField(j, "max_gradient_residual", &o.max_gradient_residual);
}

void to_json(json& j, const CandidateEvaluatorOptions& o) {
  j = {{"constraint_margin", JsonNumber(o.constraint_margin)},
       {"sensitivity_max_residual", JsonNumber(o.sensitivity_max_residual)},
       {"polish_for_gradients", o.polish_for_gradients},
       {"cache_size", o.cache_size}};
}

void from_json(const json& j, CandidateEvaluatorOptions& o) {
  internal::RequireObject(j, "candidate evaluator options");
  ReadField(j, "constraint_margin", &o.constraint_margin);
  ReadField(j, "sensitivity_max_residual", &o.sensitivity_max_residual);
  ReadField(j, "polish_for_gradients", &o.polish_for_gradients);
  ReadField(j, "cache_size", &o.cache_size);
}

void to_json(json& j, const StrategyConfig& c) {
  j = {{"evolution", c.evolution}, {"ipopt", c.ipopt}, {"cmaes", c.cmaes}, {"nlopt", c.nlopt}};
}

void from_json(const json& j, StrategyConfig& c) {
  internal::RequireObject(j, "strategy options");
  ReadObject(j, "evolution", &c.evolution);
  ReadObject(j, "ipopt", &c.ipopt);
  ReadObject(j, "cmaes", &c.cmaes);
  ReadObject(j, "nlopt", &c.nlopt);
}

json StrategyOptionsJson(const std::string& name, const StrategyConfig& config) {
  if (name == "evolution") return config.evolution;
  if (name.rfind("nlopt:", 0) == 0) return config.nlopt;
  if (name == "ipopt") return config.ipopt;
  if (name == "cmaes") return config.cmaes;
  return json::object();
}

// ---------------------------------------------------------------------------------------------
// Run options and problem.

void to_json(json& j, const RunOptions& o) {
  j = {{"seed", o.seed},
       {"threads", o.threads},
       {"max_evaluations", o.max_evaluations},
       {"time_limit_s", JsonNumber(o.time_limit_s)}};
}

void from_json(const json& j, RunOptions& o) {
  internal::RequireObject(j, "run options");
  ReadField(j, "seed", &o.seed);
  ReadField(j, "threads", &o.threads);
  ReadField(j, "max_evaluations", &o.max_evaluations);
  ReadField(j, "time_limit_s", &o.time_limit_s, std::numeric_limits<double>::infinity());
}

void to_json(json& j, const ValidityOptions& o) {
  j = {{"min_rod_clearance", JsonNumber(o.min_rod_clearance)},
       {"check_rod_clearance", o.check_rod_clearance},
       {"min_cable_length", JsonNumber(o.min_cable_length)},
       {"max_cable_length", JsonNumber(o.max_cable_length)}};
}

void from_json(const json& j, ValidityOptions& o) {
  internal::RequireObject(j, "validity options");
  ReadField(j, "min_rod_clearance", &o.min_rod_clearance);
  ReadField(j, "check_rod_clearance", &o.check_rod_clearance);
  ReadField(j, "min_cable_length", &o.min_cable_length);
  ReadField(j, "max_cable_length", &o.max_cable_length);
}

void to_json(json& j, const SearchProblem& p) {
  j = {{"actuated_cables", p.actuated_cables},
       {"fixed_force", JsonNumber(p.fixed_force)},
       {"force_min", JsonNumber(p.force_min)},
       {"force_max", JsonNumber(p.force_max)},
       {"objective_kind", ToString(p.objective_kind)},
       {"objective_actuator_error", JsonNumber(p.objective_actuator_error)},
       {"objective_stiffness_error", JsonNumber(p.objective_stiffness_error)},
       {"objective_rest_length_error", JsonNumber(p.objective_rest_length_error)},
       {"robust_form", ToString(p.robust_form)},
       {"robust_scenarios", p.robust_scenarios},
       {"robust_scenario_seed", p.robust_scenario_seed},
       {"robust_scenario_max_jump", JsonNumber(p.robust_scenario_max_jump)},
       {"robust_jump_first_order", p.robust_jump_first_order},
       {"robust_cvar_samples", p.robust_cvar_samples},
       {"robust_cvar_tail", JsonNumber(p.robust_cvar_tail)}};
  j.update(json(p.objective));
  j.update(json(p.validity));
}

void from_json(const json& j, SearchProblem& p) {
  internal::RequireObject(j, "problem");
  ReadField(j, "actuated_cables", &p.actuated_cables);
  ReadField(j, "fixed_force", &p.fixed_force);
  ReadField(j, "force_min", &p.force_min);
  ReadField(j, "force_max", &p.force_max);
  ReadEnum(j, "objective_kind", &p.objective_kind, &ObjectiveKindFromString);
  ReadField(j, "objective_actuator_error", &p.objective_actuator_error);
  ReadField(j, "objective_stiffness_error", &p.objective_stiffness_error);
  ReadField(j, "objective_rest_length_error", &p.objective_rest_length_error);
  ReadEnum(j, "robust_form", &p.robust_form, &RobustFormFromString);
  ReadField(j, "robust_scenarios", &p.robust_scenarios);
  ReadField(j, "robust_scenario_seed", &p.robust_scenario_seed);
  ReadField(j, "robust_scenario_max_jump", &p.robust_scenario_max_jump);
  ReadField(j, "robust_jump_first_order", &p.robust_jump_first_order);
  ReadField(j, "robust_cvar_samples", &p.robust_cvar_samples);
  ReadField(j, "robust_cvar_tail", &p.robust_cvar_tail);
  from_json(j, p.objective);
  from_json(j, p.validity);
}

// ---------------------------------------------------------------------------------------------
// Results.

void to_json(json& j, const GenerationLog& g) {
  json forces = json::array();
  for (const Eigen::VectorXd& f : g.forces) forces.push_back(JsonVector(f));
  j = {{"scores", JsonNumbers(g.scores)},
       {"valid", g.valid},
       {"min", JsonNumber(g.min)},
       {"mean", JsonNumber(g.mean)},
       {"failures", g.failures},
       {"invalid", g.invalid},
       {"center", JsonVector(g.center)},
       {"best_sample", g.best_sample},
       {"forces", std::move(forces)}};
  if (!g.objectives.empty()) j["objectives"] = JsonNumbers(g.objectives);
}

void from_json(const json& j, GenerationLog& g) {
  internal::RequireObject(j, "generation");
  ReadField(j, "scores", &g.scores);
  ReadField(j, "valid", &g.valid);
  g.objectives.clear();
  if (j.contains("objectives")) ReadField(j, "objectives", &g.objectives);
  ReadField(j, "min", &g.min);
  ReadField(j, "mean", &g.mean);
  ReadField(j, "failures", &g.failures);
  ReadField(j, "invalid", &g.invalid);
  ReadField(j, "center", &g.center);
  ReadField(j, "best_sample", &g.best_sample);
  if (const auto it = j.find("forces"); it != j.end()) {
    if (!it->is_array()) throw FieldError("forces", internal::DescribeJson(*it) + "; must be a list of force vectors");
    g.forces.clear();
    for (std::size_t i = 0; i < it->size(); ++i) {
      Eigen::VectorXd f;
      ReadField(json{{"forces[" + std::to_string(i) + "]", (*it)[i]}}, "forces[" + std::to_string(i) + "]", &f);
      g.forces.push_back(std::move(f));
    }
  }
}

void to_json(json& j, const CandidateEvaluation& c) {
  j = c.equilibrium;
  j.update(json(c.evaluation));
  j["rod_clearance"] = c.clearance;
  j["decision"] = JsonVector(c.forces);
  j["converged"] = c.converged;
  j["valid"] = c.valid;
  j["invalid_reason"] = c.invalid_reason;
  j["objective_value"] = JsonNumber(c.objective_value);
  // +infinity (pairs outside the objective) is written as null, and read back as +infinity.
  j["objective_distances"] = JsonVector(c.objective_distances);
  j["step"] = c.step ? json(*c.step) : json(nullptr);
  json actuations = json::array(), positions = json::array();
  for (const Eigen::VectorXd& a : c.scenario_actuations) actuations.push_back(JsonVector(a));
  for (const Positions& x : c.scenario_positions) positions.push_back(internal::JsonPoints(x));
  j["scenario_actuations"] = std::move(actuations);
  j["scenario_positions"] = std::move(positions);
  j["objective_scenarios"] = std::vector<int>(c.objective_scenarios.data(),
                                              c.objective_scenarios.data() + c.objective_scenarios.size());
  j["scenario_solves"] = c.scenario_solves;
}

void from_json(const json& j, CandidateEvaluation& c) {
  internal::RequireObject(j, "candidate");
  from_json(j, c.equilibrium);
  from_json(j, c.evaluation);
  if (const auto it = j.find("rod_clearance"); it != j.end()) {
    try {
      from_json(*it, c.clearance);
    } catch (const FieldError& e) {
      throw FieldError("rod_clearance." + e.path(), e.rule());
    }
  }
  ReadField(j, "decision", &c.forces);
  ReadField(j, "converged", &c.converged);
  ReadField(j, "valid", &c.valid);
  ReadField(j, "invalid_reason", &c.invalid_reason);
  ReadField(j, "objective_value", &c.objective_value);
  if (const auto it = j.find("objective_distances"); it != j.end()) {
    const std::vector<double> values = internal::NumbersFromJson(
        *it, "objective_distances", std::numeric_limits<double>::infinity());
    c.objective_distances = Eigen::Map<const Eigen::VectorXd>(values.data(), values.size());
  }
  if (const auto it = j.find("scenario_actuations"); it != j.end()) {
    if (!it->is_array()) throw FieldError("scenario_actuations", internal::DescribeJson(*it) + "; must be a list of force vectors");
    c.scenario_actuations.clear();
    for (std::size_t i = 0; i < it->size(); ++i) {
      const std::string key = "scenario_actuations[" + std::to_string(i) + "]";
      Eigen::VectorXd a;
      ReadField(json{{key, (*it)[i]}}, key, &a);
      c.scenario_actuations.push_back(std::move(a));
    }
  }
  if (const auto it = j.find("scenario_positions"); it != j.end()) {
    if (!it->is_array()) throw FieldError("scenario_positions", internal::DescribeJson(*it) + "; must be a list of node lists");
    c.scenario_positions.clear();
    for (std::size_t i = 0; i < it->size(); ++i) {
      const std::string key = "scenario_positions[" + std::to_string(i) + "]";
      Positions x;
      ReadField(json{{key, (*it)[i]}}, key, &x);
      c.scenario_positions.push_back(std::move(x));
    }
  }
  if (const auto it = j.find("objective_scenarios"); it != j.end()) {
    std::vector<int> scenarios;
    ReadField(j, "objective_scenarios", &scenarios);
    c.objective_scenarios = Eigen::Map<const Eigen::VectorXi>(scenarios.data(), static_cast<Eigen::Index>(scenarios.size()));
  }
  ReadField(j, "scenario_solves", &c.scenario_solves);
  if (const auto it = j.find("step"); it != j.end() && !it->is_null()) {
    StepReport step;
    try {
      from_json(*it, step);
    } catch (const FieldError& e) {
      throw FieldError("step." + e.path(), e.rule());
    }
    c.step = std::move(step);
  }
}

void to_json(json& j, const SearchResult& r) {
  json generations = json::array();
  for (const GenerationLog& g : r.generations) generations.push_back(g);
  j = {{"strategy", r.strategy},
       {"termination", ToString(r.termination)},
       {"message", r.message},
       {"found", r.found()},
       {"interrupted", r.termination == SearchTermination::kInterrupted},
       {"best", r.found() ? json(r.best) : json(nullptr)},
       {"generations", std::move(generations)},
       {"best_score_after_evaluation", JsonNumbers(r.best_score_after_evaluation)},
       {"evaluations", r.evaluations},
       {"failures", r.failures},
       {"invalid", r.invalid},
       {"scenario_solves", r.scenario_solves},
       {"wall_time_s", JsonNumber(r.wall_time_s)},
       {"seed", r.seed},
       {"threads", r.threads}};
}

void from_json(const json& j, SearchResult& r) {
  internal::RequireObject(j, "search result");
  ReadField(j, "strategy", &r.strategy);
  ReadEnum(j, "termination", &r.termination, &SearchTerminationFromString);
  ReadField(j, "message", &r.message);
  if (const auto it = j.find("best"); it != j.end() && !it->is_null()) {
    ReadObject(j, "best", &r.best);
    // Only a valid best is written; files from before "valid" was written say so by "found".
    if (!it->contains("valid")) r.best.valid = j.value("found", true);
  } else {
    r.best = CandidateEvaluation{};
  }
  if (const auto it = j.find("generations"); it != j.end()) {
    if (!it->is_array()) throw FieldError("generations", internal::DescribeJson(*it) + "; must be a list");
    r.generations.clear();
    for (std::size_t g = 0; g < it->size(); ++g) {
      const std::string key = "generations[" + std::to_string(g) + "]";
      GenerationLog log;
      ReadObject(json{{key, (*it)[g]}}, key, &log);
      r.generations.push_back(std::move(log));
    }
  }
  // null: no valid score yet (+infinity in the library).
  if (const auto it = j.find("best_score_after_evaluation"); it != j.end()) {
    r.best_score_after_evaluation =
        internal::NumbersFromJson(*it, "best_score_after_evaluation", std::numeric_limits<double>::infinity());
  }
  ReadField(j, "evaluations", &r.evaluations);
  ReadField(j, "failures", &r.failures);
  ReadField(j, "invalid", &r.invalid);
  ReadField(j, "scenario_solves", &r.scenario_solves);
  ReadField(j, "wall_time_s", &r.wall_time_s);
  ReadField(j, "seed", &r.seed);
  ReadField(j, "threads", &r.threads);
}

json SearchResultRecordJson(const Structure& structure, const SearchProblem& problem,
                            const SearchResult& result) {
  json out = result;
  if (result.found()) {
    const CandidateEvaluation& best = result.best;
    json record = EquilibriumRecordJson(structure, problem.FullActuation(best.forces), best.equilibrium,
                                        &best.evaluation, &best.clearance);
    record.update(json(best));  // adds decision, valid, invalid_reason
    // The step checks of the answer in the grouped form of the result files (step/json.h).
    record.erase("step");
    if (best.step) record["step_check"] = StepReportJson(*best.step);
    out["best"] = std::move(record);
  }
  return out;
}

SearchResult SearchResultFromJsonText(const std::string& text, const std::string& source_name,
                                      json* document) {
  const std::string prefix = "result file '" + source_name + "'";
  json parsed;
  try {
    parsed = json::parse(text);
  } catch (const json::exception& e) {
    throw std::invalid_argument(prefix + ": not JSON: " + e.what());
  }
  const std::string rule = "; must be a result.json written by tensegrity search or SearchResultRecordJson";
  if (!parsed.is_object()) throw std::invalid_argument(prefix + ": the top level is not an object" + rule);
  if (!parsed.contains("strategy") || !parsed["strategy"].is_string()) {
    throw std::invalid_argument(prefix + ": no string 'strategy'" + rule);
  }
  if (!parsed.contains("seed") || !parsed["seed"].is_number_unsigned()) {
    throw std::invalid_argument(prefix + ": key 'seed' must be an unsigned integer" + rule);
  }
  if (!parsed.contains("generations") || !parsed["generations"].is_array()) {
    throw std::invalid_argument(prefix + ": no list 'generations'" + rule);
  }
  SearchResult result;
  try {
    result = parsed.get<SearchResult>();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(prefix + ": " + e.what());
  }
  for (std::size_t g = 0; g < result.generations.size(); ++g) {
    const json& entry = parsed["generations"][g];
    if (!entry.contains("scores") || !entry.contains("valid") ||
        result.generations[g].scores.size() != result.generations[g].valid.size()) {
      throw std::invalid_argument(prefix + ": generation " + std::to_string(g + 1) +
                                  ": needs lists 'scores' and 'valid' of equal length");
    }
  }
  if (document != nullptr) *document = std::move(parsed);
  return result;
}

SearchResult LoadSearchResult(const std::string& path, json* document) {
  return SearchResultFromJsonText(ReadFile(path), path, document);
}

}  // namespace tensegrity
