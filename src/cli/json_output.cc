#include "cli/json_output.h"

#include <cmath>
#include <sstream>

#include "formfind/statics.h"

namespace tensegrity::cli {

using nlohmann::json;

json Number(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }

json Vector(const Eigen::VectorXd& values) {
  json out = json::array();
  for (Eigen::Index i = 0; i < values.size(); ++i) out.push_back(Number(values[i]));
  return out;
}

json Points(const Positions& positions) {
  json out = json::array();
  for (Eigen::Index i = 0; i < positions.cols(); ++i) {
    out.push_back({Number(positions(0, i)), Number(positions(1, i)), Number(positions(2, i))});
  }
  return out;
}

json ModelJson(const Structure& structure, const std::string& name) {
  json model;
  model["name"] = name;
  model["node_names"] = structure.node_names();
  model["nodes"] = Points(structure.initial_positions());
  json rods = json::array(), rod_lengths = json::array(), rod_masses = json::array(),
       rod_radii = json::array();
  for (const Rod& rod : structure.rods()) {
    rods.push_back({rod.node_a, rod.node_b});
    rod_lengths.push_back(rod.length);
    rod_masses.push_back(rod.mass);
    rod_radii.push_back(rod.radius);
  }
  json cables = json::array(), rest_lengths = json::array(), stiffness = json::array();
  for (const Cable& cable : structure.cables()) {
    cables.push_back({cable.node_a, cable.node_b});
    rest_lengths.push_back(cable.rest_length);
    stiffness.push_back(cable.stiffness);
  }
  json faces = json::array();
  for (const Face& face : structure.closed_faces()) faces.push_back(face.nodes);
  model["rods"] = rods;
  model["rod_lengths"] = rod_lengths;
  model["rod_masses"] = rod_masses;
  model["rod_radii"] = rod_radii;
  model["cables"] = cables;
  model["rest_lengths"] = rest_lengths;
  model["stiffness"] = stiffness;
  model["closed_faces"] = faces;
  const MassModel& m = structure.mass_model();
  if (!m.end_cap_masses.empty()) model["end_cap_masses"] = m.end_cap_masses;
  if (!m.actuator_masses.empty()) model["actuator_masses"] = m.actuator_masses;
  if (m.has_gravity() || m.ground_friction != MassModel().ground_friction) {
    model["gravity"] = {m.gravity.x(), m.gravity.y(), m.gravity.z()};
    model["ground_friction"] = m.ground_friction;
  }
  return model;
}

json EquilibriumJson(const Structure& structure, const Eigen::VectorXd& forces,
                     const EquilibriumResult& equilibrium, const Evaluation* evaluation,
                     const RodClearance* clearance) {
  json out;
  out["forces"] = Vector(forces);
  out["nodes"] = Points(equilibrium.positions);
  out["converged"] = equilibrium.converged();
  out["termination"] = ToString(equilibrium.termination);
  out["message"] = equilibrium.message;
  out["iterations"] = equilibrium.iterations;
  out["energy_peaks"] = equilibrium.energy_peaks;
  out["residual"] = Number(equilibrium.residual);
  out["max_rod_length_error"] = Number(equilibrium.max_rod_length_error);
  out["max_rod_length_error_during_run"] = Number(equilibrium.max_rod_length_error_during_run);
  out["stability"] = ToString(equilibrium.stability);
  const bool scored = evaluation != nullptr && evaluation->face >= 0;
  out["score"] = scored ? Number(evaluation->score) : json(nullptr);
  out["face"] = scored ? json(evaluation->face) : json(nullptr);
  out["edge"] = scored ? json(evaluation->edge) : json(nullptr);
  out["face_nodes"] = scored ? json(structure.closed_faces()[evaluation->face].nodes) : json(nullptr);
  out["center_of_mass"] = scored ? json({Number(evaluation->center_of_mass.x()),
                                         Number(evaluation->center_of_mass.y()),
                                         Number(evaluation->center_of_mass.z())})
                                 : json(nullptr);
  out["distances"] = scored ? Vector(evaluation->distances) : json(nullptr);
  if (clearance != nullptr && clearance->rod_a >= 0) {
    out["rod_clearance"] = {{"gap", Number(clearance->gap)},
                            {"rods", {clearance->rod_a, clearance->rod_b}}};
  } else {
    out["rod_clearance"] = nullptr;
  }
  out["cable_lengths"] = Vector(equilibrium.cable_lengths);
  out["cable_tensions"] = Vector(equilibrium.cable_tensions);
  Eigen::VectorXd rest(structure.num_cables());
  for (int c = 0; c < structure.num_cables(); ++c) rest[c] = structure.cable(c).rest_length;
  out["rest_lengths"] = Vector(rest);
  out["rod_compressions"] = Vector(equilibrium.rod_compressions);
  out["wall_time_s"] = Number(equilibrium.wall_time_s);
  if (equilibrium.trace) {
    out["trace"] = {{"kinetic_energy", equilibrium.trace->kinetic_energy},
                    {"force_sum", equilibrium.trace->force_sum},
                    {"peaks", equilibrium.trace->peaks}};
  }
  return out;
}

json SearchResultJson(const Structure& structure, const SearchProblem& problem,
                      const SearchResult& result) {
  json out;
  out["strategy"] = result.strategy;
  out["termination"] = ToString(result.termination);
  out["message"] = result.message;
  out["seed"] = result.seed;
  out["threads"] = result.threads;
  out["found"] = result.found();
  out["interrupted"] = result.termination == SearchTermination::kInterrupted;
  if (result.found()) {
    const CandidateEvaluation& best = result.best;
    out["best"] = EquilibriumJson(structure, problem.FullActuation(best.forces), best.equilibrium,
                                  &best.evaluation, &best.clearance);
    out["best"]["decision"] = Vector(best.forces);
  } else {
    out["best"] = nullptr;
  }
  json generations = json::array();
  for (const GenerationLog& g : result.generations) {
    json scores = json::array();
    for (double s : g.scores) scores.push_back(Number(s));
    generations.push_back({{"min", Number(g.min)},
                           {"mean", Number(g.mean)},
                           {"scores", scores},
                           {"valid", g.valid},
                           {"best_sample", g.best_sample},
                           {"failures", g.failures},
                           {"invalid", g.invalid}});
  }
  out["generations"] = generations;
  json curve = json::array();
  for (double s : result.best_score_after_evaluation) curve.push_back(Number(s));
  out["best_score_after_evaluation"] = curve;
  out["evaluations"] = result.evaluations;
  out["failures"] = result.failures;
  out["invalid"] = result.invalid;
  if (result.scenario_solves > 0) out["scenario_solves"] = result.scenario_solves;
  out["wall_time_s"] = Number(result.wall_time_s);
  return out;
}

std::string SamplesCsv(const SearchResult& result) {
  std::ostringstream os;
  os.precision(17);
  os << "generation,sample,score,converged,valid";
  int width = 0;
  for (const GenerationLog& g : result.generations) {
    if (!g.forces.empty()) width = static_cast<int>(g.forces.front().size());
  }
  for (int i = 0; i < width; ++i) os << ",f" << i;
  os << "\n";
  for (size_t k = 0; k < result.generations.size(); ++k) {
    const GenerationLog& g = result.generations[k];
    for (size_t i = 0; i < g.scores.size(); ++i) {
      const double s = g.scores[i];
      os << k + 1 << "," << i + 1 << ",";
      if (std::isfinite(s)) os << s;
      os << "," << (std::isfinite(s) ? 1 : 0) << "," << (i < g.valid.size() && g.valid[i] ? 1 : 0);
      if (i < g.forces.size()) {
        for (Eigen::Index j = 0; j < g.forces[i].size(); ++j) os << "," << g.forces[i][j];
      }
      os << "\n";
    }
  }
  return os.str();
}

std::string Dump(const json& json) { return json.dump(1) + "\n"; }

json StepReportJson(const StepReport& r) {
  json out;
  out["checks"] = {{"standing", r.standing_checked},
                   {"reachability", r.reachability_checked},
                   {"robustness", r.robustness_checked}};
  out["passed"] = r.passed;
  out["failures"] = r.failures;
  out["score"] = Number(r.score);
  out["face"] = r.face;
  out["edge"] = r.edge;
  out["stability_margin"] = Number(r.stability_margin);
  out["standing"] = {{"standing", r.standing},
                     {"min_node_height", Number(r.min_node_height)},
                     {"lowest_node", r.lowest_node},
                     {"required_node_height", Number(r.required_node_height)}};
  out["reachability"] = {{"reachable", r.reachable},
                         {"branch_distance", Number(r.branch_distance)},
                         {"reachable_score", Number(r.reachable_score)},
                         {"reachable_face", r.reachable_face},
                         {"reachable_edge", r.reachable_edge},
                         {"path_min_stability_margin", Number(r.path_min_stability_margin)},
                         {"path_min_margin_fraction", Number(r.path_min_margin_fraction)},
                         {"path_min_rod_gap", Number(r.path_min_rod_gap)},
                         {"path_min_node_height", Number(r.path_min_node_height)},
                         {"fold_fraction", Number(r.fold_fraction)},
                         {"snap_jump", Number(r.snap_jump)},
                         {"snaps", r.snaps},
                         {"path_steps", r.path_steps}};
  out["tipping"] = {{"fraction", Number(r.tipping_fraction)},
                    {"slope", Number(r.tipping_slope)},
                    {"by_snap", r.tipping_by_snap}};
  out["robustness"] = {{"bound", Number(r.robust_bound)},
                       {"corner_score", Number(r.robust_corner_score)},
                       {"samples", r.robust_samples},
                       {"p95", Number(r.robust_p95)},
                       {"valid_p95", Number(r.robust_valid_p95)},
                       {"median", Number(r.robust_median)},
                       {"worst", Number(r.robust_worst)},
                       {"same_edge_fraction", Number(r.robust_same_edge_fraction)},
                       {"valid_fraction", Number(r.robust_valid_fraction)},
                       {"linearisation_error", Number(r.robust_linearisation_error)}};
  out["cable_stroke"] = {{"min_length", Number(r.min_cable_length)},
                         {"max_length", Number(r.max_cable_length)},
                         {"min_length_over_rest", Number(r.min_length_over_rest)},
                         {"max_length_over_rest", Number(r.max_length_over_rest)}};
  return out;
}

json StepCheckOptionsJson(const StepCheckOptions& o, double min_node_height) {
  // The samples' seed only where there are samples (the per-candidate checks have none, and the
  // problem record must not change with the run's seed: resume compares it).
  json out = {{"standing", o.check_standing},
          {"reachability", o.check_reachability},
          {"robustness", o.check_robustness},
          {"min_node_height", Number(min_node_height)},
          {"branch_tolerance", o.branch_tolerance},
          {"min_stability_margin", o.min_stability_margin},
          {"min_rod_gap", Number(o.min_rod_gap)},
          {"from_state", o.start.actuation.size() > 0 ? "given" : "zero actuation"},
          {"actuator_error", o.robustness.actuator_error},
          {"stiffness_error", o.robustness.stiffness_error},
          {"rest_length_error", o.robustness.rest_length_error},
          {"robust_samples", o.robustness.samples}};
  if (o.robustness.samples > 0) out["robust_seed"] = o.robustness.seed;
  return out;
}

}  // namespace tensegrity::cli
