#include "optim/json.h"

#include <string>
#include <vector>

#include "formfind/internal/json_fields.h"

namespace tensegrity {

using nlohmann::json;
using internal::JsonNumber;
using internal::ReadEnum;
using internal::ReadField;
using internal::ReadObject;

void to_json(json& j, LinearSolverType value) { j = ToString(value); }
void from_json(const json& j, LinearSolverType& value) {
  ReadEnum(json{{"value", j}}, "value", &value, &LinearSolverTypeFromString);
}

void to_json(json& j, const NewtonSolverOptions& o) {
  j = {{"residual_tolerance", JsonNumber(o.residual_tolerance)},
       {"max_iterations", o.max_iterations},
       {"linear_solver", ToString(o.linear_solver)},
       {"dense_max_dimension", o.dense_max_dimension},
       {"globalization", ToString(o.globalization)},
       {"armijo", JsonNumber(o.armijo)},
       {"max_line_search_steps", o.max_line_search_steps},
       {"max_step", JsonNumber(o.max_step)},
       {"initial_damping", JsonNumber(o.initial_damping)},
       {"max_damping", JsonNumber(o.max_damping)},
       {"trust_region_initial_damping", JsonNumber(o.trust_region_initial_damping)},
       {"trust_region_warm_start_damping", JsonNumber(o.trust_region_warm_start_damping)},
       {"min_pivot", JsonNumber(o.min_pivot)},
       {"trust_region_damping_floor", JsonNumber(o.trust_region_damping_floor)},
       {"trust_region_corotational_model", o.trust_region_corotational_model},
       {"trust_region_cg_iterations", o.trust_region_cg_iterations},
       {"trust_region_cg_tolerance", JsonNumber(o.trust_region_cg_tolerance)},
       {"trust_region_min_gain_ratio", JsonNumber(o.trust_region_min_gain_ratio)},
       {"warm_start", ToString(o.warm_start)},
       {"warm_start_residual", JsonNumber(o.warm_start_residual)},
       {"warm_start_max_iterations", o.warm_start_max_iterations},
       {"warm_start_method", ToString(o.warm_start_method)},
       {"warm_start_max_sweeps", o.warm_start_max_sweeps},
       {"stability_tolerance", JsonNumber(o.stability_tolerance)},
       {"compute_stability", o.compute_stability},
       {"keep_symbolic_analysis", o.keep_symbolic_analysis}};
}

void from_json(const json& j, NewtonSolverOptions& o) {
  internal::RequireObject(j, "Newton solver options");
  ReadField(j, "residual_tolerance", &o.residual_tolerance);
  ReadField(j, "max_iterations", &o.max_iterations);
  ReadEnum(j, "linear_solver", &o.linear_solver, &LinearSolverTypeFromString);
  ReadField(j, "dense_max_dimension", &o.dense_max_dimension);
  ReadEnum(j, "globalization", &o.globalization, &NewtonGlobalizationFromString);
  ReadField(j, "armijo", &o.armijo);
  ReadField(j, "max_line_search_steps", &o.max_line_search_steps);
  ReadField(j, "max_step", &o.max_step);
  ReadField(j, "initial_damping", &o.initial_damping);
  ReadField(j, "max_damping", &o.max_damping);
  ReadField(j, "trust_region_initial_damping", &o.trust_region_initial_damping);
  ReadField(j, "trust_region_warm_start_damping", &o.trust_region_warm_start_damping);
  ReadField(j, "min_pivot", &o.min_pivot);
  ReadField(j, "trust_region_damping_floor", &o.trust_region_damping_floor);
  ReadField(j, "trust_region_corotational_model", &o.trust_region_corotational_model);
  ReadField(j, "trust_region_cg_iterations", &o.trust_region_cg_iterations);
  ReadField(j, "trust_region_cg_tolerance", &o.trust_region_cg_tolerance);
  ReadField(j, "trust_region_min_gain_ratio", &o.trust_region_min_gain_ratio);
  ReadEnum(j, "warm_start", &o.warm_start, &NewtonWarmStartFromString);
  ReadField(j, "warm_start_residual", &o.warm_start_residual);
  ReadField(j, "warm_start_max_iterations", &o.warm_start_max_iterations);
  ReadEnum(j, "warm_start_method", &o.warm_start_method, &NewtonWarmStartMethodFromString);
  ReadField(j, "warm_start_max_sweeps", &o.warm_start_max_sweeps);
  ReadField(j, "stability_tolerance", &o.stability_tolerance);
  ReadField(j, "compute_stability", &o.compute_stability);
  ReadField(j, "keep_symbolic_analysis", &o.keep_symbolic_analysis);
}

void to_json(json& j, const CeresSolverOptions& o) {
  j = {{"residual_tolerance", JsonNumber(o.residual_tolerance)},
       {"polish_residual", JsonNumber(o.polish_residual)},
       {"max_energy_iterations", o.max_energy_iterations},
       {"lbfgs_rank", o.lbfgs_rank},
       {"max_polish_iterations", o.max_polish_iterations},
       {"sparse_min_rods", o.sparse_min_rods},
       {"time_limit_s", JsonNumber(o.time_limit_s)}};
}

void from_json(const json& j, CeresSolverOptions& o) {
  internal::RequireObject(j, "Ceres solver options");
  ReadField(j, "residual_tolerance", &o.residual_tolerance);
  ReadField(j, "polish_residual", &o.polish_residual);
  ReadField(j, "max_energy_iterations", &o.max_energy_iterations);
  ReadField(j, "lbfgs_rank", &o.lbfgs_rank);
  ReadField(j, "max_polish_iterations", &o.max_polish_iterations);
  ReadField(j, "sparse_min_rods", &o.sparse_min_rods);
  // max_time_s: the name before time_limit_s.
  ReadField(j, "max_time_s", &o.time_limit_s, std::numeric_limits<double>::infinity());
  ReadField(j, "time_limit_s", &o.time_limit_s, std::numeric_limits<double>::infinity());
}

void to_json(json& j, GroundContact value) { j = ToString(value); }
void from_json(const json& j, GroundContact& value) {
  ReadEnum(json{{"value", j}}, "value", &value, &GroundContactFromString);
}

void to_json(json& j, const GroundedStaticsOptions& o) {
  j = {{"support_nodes", {o.support_nodes[0], o.support_nodes[1], o.support_nodes[2]}},
       {"contact", ToString(o.contact)},
       {"residual_tolerance", JsonNumber(o.residual_tolerance)},
       {"max_iterations", o.max_iterations},
       {"max_step", JsonNumber(o.max_step)},
       {"stability_tolerance", JsonNumber(o.stability_tolerance)},
       {"mass_safety_factor", JsonNumber(o.mass_safety_factor)}};
}

void from_json(const json& j, GroundedStaticsOptions& o) {
  internal::RequireObject(j, "grounded statics options");
  std::vector<int> nodes(o.support_nodes.begin(), o.support_nodes.end());
  ReadField(j, "support_nodes", &nodes);
  if (nodes.size() != 3) {
    throw internal::FieldError("support_nodes", std::to_string(nodes.size()) +
                                                    " node indices; must be three");
  }
  for (int k = 0; k < 3; ++k) o.support_nodes[k] = nodes[k];
  ReadEnum(j, "contact", &o.contact, &GroundContactFromString);
  ReadField(j, "residual_tolerance", &o.residual_tolerance);
  ReadField(j, "max_iterations", &o.max_iterations);
  ReadField(j, "max_step", &o.max_step);
  ReadField(j, "stability_tolerance", &o.stability_tolerance);
  ReadField(j, "mass_safety_factor", &o.mass_safety_factor);
}

void to_json(json& j, const ViabilityOptions& o) {
  j = {{"contact", ToString(o.contact)},
       {"min_height_ratio", JsonNumber(o.min_height_ratio)},
       {"ground_tolerance", JsonNumber(o.ground_tolerance)},
       {"residual_tolerance", JsonNumber(o.residual_tolerance)},
       {"max_iterations", o.max_iterations}};
}

void from_json(const json& j, ViabilityOptions& o) {
  internal::RequireObject(j, "viability options");
  ReadEnum(j, "contact", &o.contact, &GroundContactFromString);
  ReadField(j, "min_height_ratio", &o.min_height_ratio);
  ReadField(j, "ground_tolerance", &o.ground_tolerance);
  ReadField(j, "residual_tolerance", &o.residual_tolerance);
  ReadField(j, "max_iterations", &o.max_iterations);
}

void to_json(json& j, const SensitivityOptions& o) {
  j = {{"max_residual", JsonNumber(o.max_residual)},
       {"linear_solver", ToString(o.linear_solver)},
       {"dense_max_dimension", o.dense_max_dimension},
       {"singular_tolerance", JsonNumber(o.singular_tolerance)},
       {"stability_tolerance", JsonNumber(o.stability_tolerance)},
       {"invariance_tolerance", JsonNumber(o.invariance_tolerance)}};
}

void from_json(const json& j, SensitivityOptions& o) {
  internal::RequireObject(j, "sensitivity options");
  ReadField(j, "max_residual", &o.max_residual);
  ReadEnum(j, "linear_solver", &o.linear_solver, &LinearSolverTypeFromString);
  ReadField(j, "dense_max_dimension", &o.dense_max_dimension);
  ReadField(j, "singular_tolerance", &o.singular_tolerance);
  ReadField(j, "stability_tolerance", &o.stability_tolerance);
  ReadField(j, "invariance_tolerance", &o.invariance_tolerance);
}

void to_json(json& j, const EquilibriumSolverOptions& o) {
  j = {{"dr", o.dr}, {"newton", o.newton}, {"ceres", o.ceres}};
}

void from_json(const json& j, EquilibriumSolverOptions& o) {
  internal::RequireObject(j, "equilibrium solver options");
  ReadObject(j, "dr", &o.dr);
  ReadObject(j, "newton", &o.newton);
  ReadObject(j, "ceres", &o.ceres);
}

json SolverOptionsJson(const std::string& name, const EquilibriumSolverOptions& options) {
  if (name == "dr") return options.dr;
  if (name == "newton") return options.newton;
  if (name == "ceres") return options.ceres;
  return json::object();
}

}  // namespace tensegrity
