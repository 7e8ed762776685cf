#include "step/json.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "formfind/internal/json_fields.h"
#include "formfind/json.h"
#include "optim/json.h"

namespace tensegrity {

using internal::JsonNumber;
using internal::JsonPoints;
using internal::JsonVector;
using internal::ReadField;
using internal::ReadObject;
using nlohmann::json;

namespace {

void ReadStrings(const json& j, const std::string& key, std::vector<std::string>* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  const std::string rule = "; must be a list of strings";
  if (!it->is_array()) throw internal::FieldError(key, internal::DescribeJson(*it) + rule);
  std::vector<std::string> out;
  for (const json& item : *it) {
    if (!item.is_string()) throw internal::FieldError(key, internal::DescribeJson(item) + rule);
    out.push_back(item.get<std::string>());
  }
  *value = std::move(out);
}

}  // namespace

void to_json(json& j, const RampOptions& o) {
  j = {{"initial_step", JsonNumber(o.initial_step)},
       {"max_step", JsonNumber(o.max_step)},
       {"min_step", JsonNumber(o.min_step)},
       {"residual_tolerance", JsonNumber(o.residual_tolerance)},
       {"path_residual_tolerance", JsonNumber(o.path_residual_tolerance)},
       {"max_corrector_iterations", o.max_corrector_iterations},
       {"max_correction_ratio", JsonNumber(o.max_correction_ratio)},
       {"corrector_floor", JsonNumber(o.corrector_floor)},
       {"snap_distance", JsonNumber(o.snap_distance)},
       {"tipping_tolerance", JsonNumber(o.tipping_tolerance)},
       {"record_points", o.record_points},
       {"compute_margin", o.compute_margin},
       {"find_tipping", o.find_tipping},
       {"standing_face", o.standing_face},
       {"min_node_height", JsonNumber(o.min_node_height)}};
}

void from_json(const json& j, RampOptions& o) {
  internal::RequireObject(j, "ramp options");
  ReadField(j, "initial_step", &o.initial_step);
  ReadField(j, "max_step", &o.max_step);
  ReadField(j, "min_step", &o.min_step);
  ReadField(j, "residual_tolerance", &o.residual_tolerance);
  ReadField(j, "path_residual_tolerance", &o.path_residual_tolerance);
  ReadField(j, "max_corrector_iterations", &o.max_corrector_iterations);
  ReadField(j, "max_correction_ratio", &o.max_correction_ratio);
  ReadField(j, "corrector_floor", &o.corrector_floor);
  ReadField(j, "snap_distance", &o.snap_distance);
  ReadField(j, "tipping_tolerance", &o.tipping_tolerance);
  ReadField(j, "record_points", &o.record_points);
  ReadField(j, "compute_margin", &o.compute_margin);
  ReadField(j, "find_tipping", &o.find_tipping);
  ReadField(j, "standing_face", &o.standing_face);
  ReadField(j, "min_node_height", &o.min_node_height);
}

void to_json(json& j, const StepStart& o) {
  j = {{"actuation", JsonVector(o.actuation)},
       {"positions", JsonPoints(o.positions)}};
}

void from_json(const json& j, StepStart& o) {
  internal::RequireObject(j, "step start");
  ReadField(j, "actuation", &o.actuation);
  ReadField(j, "positions", &o.positions);
}

void to_json(json& j, const RobustnessOptions& o) {
  j = {{"actuator_error", JsonNumber(o.actuator_error)},
       {"stiffness_error", JsonNumber(o.stiffness_error)},
       {"rest_length_error", JsonNumber(o.rest_length_error)},
       {"force_min", JsonNumber(o.force_min)},
       {"samples", o.samples},
       {"min_valid_fraction", o.min_valid_fraction},
       {"seed", o.seed},
       {"threads", o.threads},
       {"warm_start", o.warm_start}};
}

void from_json(const json& j, RobustnessOptions& o) {
  internal::RequireObject(j, "robustness options");
  ReadField(j, "actuator_error", &o.actuator_error);
  ReadField(j, "stiffness_error", &o.stiffness_error);
  ReadField(j, "rest_length_error", &o.rest_length_error);
  ReadField(j, "force_min", &o.force_min);
  ReadField(j, "samples", &o.samples);
  ReadField(j, "min_valid_fraction", &o.min_valid_fraction);
  ReadField(j, "seed", &o.seed);
  ReadField(j, "threads", &o.threads);
  ReadField(j, "warm_start", &o.warm_start);
}

void to_json(json& j, const LandingMasses& o) {
  j = {{"rod_masses", o.rod_masses}, {"mass_model", o.mass_model}, {"description", o.description}};
}

void from_json(const json& j, LandingMasses& o) {
  internal::RequireObject(j, "landing masses");
  ReadField(j, "rod_masses", &o.rod_masses);
  ReadObject(j, "mass_model", &o.mass_model);
  ReadField(j, "description", &o.description);
}

void to_json(json& j, const StepCheckOptions& o) {
  j = {{"evaluation", o.evaluation},
       {"check_standing", o.check_standing},
       {"min_node_height", JsonNumber(o.min_node_height)},
       {"check_reachability", o.check_reachability},
       {"branch_tolerance", JsonNumber(o.branch_tolerance)},
       {"min_stability_margin", JsonNumber(o.min_stability_margin)},
       {"min_rod_gap", JsonNumber(o.min_rod_gap)},
       {"min_cable_length", JsonNumber(o.min_cable_length)},
       {"max_cable_length", JsonNumber(o.max_cable_length)},
       {"stroke_cables", o.stroke_cables},
       {"ramp", o.ramp},
       {"start", o.start},
       {"check_robustness", o.check_robustness},
       {"robustness", o.robustness},
       {"ground_contact", ToString(o.ground_contact)},
       {"viability", o.viability},
       {"landing", o.landing ? json(*o.landing) : json(nullptr)},
       {"landing_note", o.landing_note}};
}

void from_json(const json& j, StepCheckOptions& o) {
  internal::RequireObject(j, "step check options");
  ReadObject(j, "evaluation", &o.evaluation);
  ReadField(j, "check_standing", &o.check_standing);
  ReadField(j, "min_node_height", &o.min_node_height);
  ReadField(j, "check_reachability", &o.check_reachability);
  ReadField(j, "branch_tolerance", &o.branch_tolerance);
  ReadField(j, "min_stability_margin", &o.min_stability_margin);
  ReadField(j, "min_rod_gap", &o.min_rod_gap);
  ReadField(j, "min_cable_length", &o.min_cable_length);
  ReadField(j, "max_cable_length", &o.max_cable_length);
  ReadField(j, "stroke_cables", &o.stroke_cables);
  ReadObject(j, "ramp", &o.ramp);
  ReadObject(j, "start", &o.start);
  ReadField(j, "check_robustness", &o.check_robustness);
  ReadObject(j, "robustness", &o.robustness);
  internal::ReadEnum(j, "ground_contact", &o.ground_contact, &GroundContactFromString);
  ReadObject(j, "viability", &o.viability);
  if (const auto it = j.find("landing"); it != j.end()) {
    if (it->is_null()) {
      o.landing.reset();
    } else {
      LandingMasses masses = o.landing.value_or(LandingMasses{});
      ReadObject(j, "landing", &masses);
      o.landing = std::move(masses);
    }
  }
  ReadField(j, "landing_note", &o.landing_note);
}

void to_json(json& j, const StepReport& o) {
  j = {{"standing_checked", o.standing_checked},
       {"reachability_checked", o.reachability_checked},
       {"robustness_checked", o.robustness_checked},
       {"passed", o.passed},
       {"failures", o.failures},
       {"score", JsonNumber(o.score)},
       {"face", o.face},
       {"edge", o.edge},
       {"stability_margin", JsonNumber(o.stability_margin)},
       {"standing", o.standing},
       {"min_node_height", JsonNumber(o.min_node_height)},
       {"lowest_node", o.lowest_node},
       {"required_node_height", JsonNumber(o.required_node_height)},
       {"reachable", o.reachable},
       {"branch_distance", JsonNumber(o.branch_distance)},
       {"reachable_score", JsonNumber(o.reachable_score)},
       {"reachable_face", o.reachable_face},
       {"reachable_edge", o.reachable_edge},
       {"path_min_stability_margin", JsonNumber(o.path_min_stability_margin)},
       {"path_min_margin_fraction", JsonNumber(o.path_min_margin_fraction)},
       {"path_min_rod_gap", JsonNumber(o.path_min_rod_gap)},
       {"path_min_node_height", JsonNumber(o.path_min_node_height)},
       {"fold_fraction", JsonNumber(o.fold_fraction)},
       {"snap_jump", JsonNumber(o.snap_jump)},
       {"snaps", o.snaps},
       {"path_steps", o.path_steps},
       {"path_corrector_iterations", o.path_corrector_iterations},
       {"path_rejected_steps", o.path_rejected_steps},
       {"tipping_fraction", JsonNumber(o.tipping_fraction)},
       {"tipping_slope", JsonNumber(o.tipping_slope)},
       {"tipping_by_snap", o.tipping_by_snap},
       {"tipping_positions", JsonPoints(o.tipping_positions)},
       {"tipping_point_fraction", JsonNumber(o.tipping_point_fraction)},
       {"tipping_face", o.tipping_face},
       {"tipping_edge", o.tipping_edge},
       {"robust_bound", JsonNumber(o.robust_bound)},
       {"robust_corner_score", JsonNumber(o.robust_corner_score)},
       {"robust_samples", o.robust_samples},
       {"robust_p95", JsonNumber(o.robust_p95)},
       {"robust_valid_p95", JsonNumber(o.robust_valid_p95)},
       {"robust_median", JsonNumber(o.robust_median)},
       {"robust_worst", JsonNumber(o.robust_worst)},
       {"robust_same_edge_fraction", JsonNumber(o.robust_same_edge_fraction)},
       {"robust_valid_fraction", JsonNumber(o.robust_valid_fraction)},
       {"robust_linearisation_error", JsonNumber(o.robust_linearisation_error)},
       {"min_cable_length", JsonNumber(o.min_cable_length)},
       {"max_cable_length", JsonNumber(o.max_cable_length)},
       {"min_length_over_rest", JsonNumber(o.min_length_over_rest)},
       {"max_length_over_rest", JsonNumber(o.max_length_over_rest)},
       {"path_min_cable_length", JsonNumber(o.path_min_cable_length)},
       {"path_min_cable", o.path_min_cable},
       {"path_min_cable_fraction", JsonNumber(o.path_min_cable_fraction)},
       {"path_max_cable_length", JsonNumber(o.path_max_cable_length)},
       {"path_max_cable", o.path_max_cable},
       {"path_max_cable_fraction", JsonNumber(o.path_max_cable_fraction)},
       {"path_min_length_over_rest", JsonNumber(o.path_min_length_over_rest)},
       {"path_max_length_over_rest", JsonNumber(o.path_max_length_over_rest)},
       {"viability_checked", o.viability_checked},
       {"viable", o.viable},
       {"viability_nodes", std::vector<int>(o.viability_nodes.begin(), o.viability_nodes.end())},
       {"viability_message", o.viability_message},
       {"viability_masses", o.viability_masses},
       {"viability_total_mass", JsonNumber(o.viability_total_mass)},
       {"viability_gravity", JsonNumber(o.viability_gravity)},
       {"viability_from_gravity_shape", o.viability_from_gravity_shape},
       {"viability_note", o.viability_note},
       {"wall_time_s", JsonNumber(o.wall_time_s)}};
}

void from_json(const json& j, StepReport& o) {
  internal::RequireObject(j, "step report");
  ReadField(j, "standing_checked", &o.standing_checked);
  ReadField(j, "reachability_checked", &o.reachability_checked);
  ReadField(j, "robustness_checked", &o.robustness_checked);
  ReadField(j, "passed", &o.passed);
  ReadStrings(j, "failures", &o.failures);
  ReadField(j, "score", &o.score);
  ReadField(j, "face", &o.face);
  ReadField(j, "edge", &o.edge);
  ReadField(j, "stability_margin", &o.stability_margin);
  ReadField(j, "standing", &o.standing);
  ReadField(j, "min_node_height", &o.min_node_height);
  ReadField(j, "lowest_node", &o.lowest_node);
  ReadField(j, "required_node_height", &o.required_node_height);
  ReadField(j, "reachable", &o.reachable);
  ReadField(j, "branch_distance", &o.branch_distance);
  ReadField(j, "reachable_score", &o.reachable_score);
  ReadField(j, "reachable_face", &o.reachable_face);
  ReadField(j, "reachable_edge", &o.reachable_edge);
  ReadField(j, "path_min_stability_margin", &o.path_min_stability_margin);
  ReadField(j, "path_min_margin_fraction", &o.path_min_margin_fraction);
  ReadField(j, "path_min_rod_gap", &o.path_min_rod_gap);
  ReadField(j, "path_min_node_height", &o.path_min_node_height);
  ReadField(j, "fold_fraction", &o.fold_fraction);
  ReadField(j, "snap_jump", &o.snap_jump);
  ReadField(j, "snaps", &o.snaps);
  ReadField(j, "path_steps", &o.path_steps);
  ReadField(j, "path_corrector_iterations", &o.path_corrector_iterations);
  ReadField(j, "path_rejected_steps", &o.path_rejected_steps);
  ReadField(j, "tipping_fraction", &o.tipping_fraction);
  ReadField(j, "tipping_slope", &o.tipping_slope);
  ReadField(j, "tipping_by_snap", &o.tipping_by_snap);
  ReadField(j, "tipping_positions", &o.tipping_positions);
  ReadField(j, "tipping_point_fraction", &o.tipping_point_fraction);
  ReadField(j, "tipping_face", &o.tipping_face);
  ReadField(j, "tipping_edge", &o.tipping_edge);
  ReadField(j, "robust_bound", &o.robust_bound);
  ReadField(j, "robust_corner_score", &o.robust_corner_score);
  ReadField(j, "robust_samples", &o.robust_samples);
  ReadField(j, "robust_p95", &o.robust_p95);
  // +infinity (more than 5 % of the samples invalid) is written as null, read back as +infinity.
  if (const auto it = j.find("robust_valid_p95"); it != j.end()) {
    o.robust_valid_p95 = it->is_null() ? std::numeric_limits<double>::infinity()
                                       : internal::NumberFromJson(*it, "robust_valid_p95");
  }
  ReadField(j, "robust_median", &o.robust_median);
  ReadField(j, "robust_worst", &o.robust_worst);
  ReadField(j, "robust_same_edge_fraction", &o.robust_same_edge_fraction);
  ReadField(j, "robust_valid_fraction", &o.robust_valid_fraction);
  ReadField(j, "robust_linearisation_error", &o.robust_linearisation_error);
  ReadField(j, "min_cable_length", &o.min_cable_length);
  ReadField(j, "max_cable_length", &o.max_cable_length);
  ReadField(j, "min_length_over_rest", &o.min_length_over_rest);
  ReadField(j, "max_length_over_rest", &o.max_length_over_rest);
  ReadField(j, "path_min_cable_length", &o.path_min_cable_length);
  ReadField(j, "path_min_cable", &o.path_min_cable);
  ReadField(j, "path_min_cable_fraction", &o.path_min_cable_fraction);
  ReadField(j, "path_max_cable_length", &o.path_max_cable_length);
  ReadField(j, "path_max_cable", &o.path_max_cable);
  ReadField(j, "path_max_cable_fraction", &o.path_max_cable_fraction);
  ReadField(j, "path_min_length_over_rest", &o.path_min_length_over_rest);
  ReadField(j, "path_max_length_over_rest", &o.path_max_length_over_rest);
  ReadField(j, "viability_checked", &o.viability_checked);
  ReadField(j, "viable", &o.viable);
  std::vector<int> nodes(o.viability_nodes.begin(), o.viability_nodes.end());
  ReadField(j, "viability_nodes", &nodes);
  if (nodes.size() != 3) {
    throw std::invalid_argument("step report: viability_nodes has " + std::to_string(nodes.size()) +
                                " entries; must be 3 node indices");
  }
  std::copy(nodes.begin(), nodes.end(), o.viability_nodes.begin());
  ReadField(j, "viability_message", &o.viability_message);
  ReadField(j, "viability_masses", &o.viability_masses);
  ReadField(j, "viability_total_mass", &o.viability_total_mass);
  ReadField(j, "viability_gravity", &o.viability_gravity);
  ReadField(j, "viability_from_gravity_shape", &o.viability_from_gravity_shape);
  ReadField(j, "viability_note", &o.viability_note);
  ReadField(j, "wall_time_s", &o.wall_time_s);
}


json StepReportJson(const StepReport& r) {
  json out;
  out["checks"] = {{"standing", r.standing_checked},
                   {"reachability", r.reachability_checked},
                   {"robustness", r.robustness_checked}};
  out["passed"] = r.passed;
  out["failures"] = r.failures;
  out["score"] = JsonNumber(r.score);
  out["face"] = r.face;
  out["edge"] = r.edge;
  out["stability_margin"] = JsonNumber(r.stability_margin);
  out["standing"] = {{"standing", r.standing},
                     {"min_node_height", JsonNumber(r.min_node_height)},
                     {"lowest_node", r.lowest_node},
                     {"required_node_height", JsonNumber(r.required_node_height)}};
  out["reachability"] = {{"reachable", r.reachable},
                         {"branch_distance", JsonNumber(r.branch_distance)},
                         {"reachable_score", JsonNumber(r.reachable_score)},
                         {"reachable_face", r.reachable_face},
                         {"reachable_edge", r.reachable_edge},
                         {"path_min_stability_margin", JsonNumber(r.path_min_stability_margin)},
                         {"path_min_margin_fraction", JsonNumber(r.path_min_margin_fraction)},
                         {"path_min_rod_gap", JsonNumber(r.path_min_rod_gap)},
                         {"path_min_node_height", JsonNumber(r.path_min_node_height)},
                         {"fold_fraction", JsonNumber(r.fold_fraction)},
                         {"snap_jump", JsonNumber(r.snap_jump)},
                         {"snaps", r.snaps},
                         {"path_steps", r.path_steps}};
  out["tipping"] = {{"fraction", JsonNumber(r.tipping_fraction)},
                    {"slope", JsonNumber(r.tipping_slope)},
                    {"by_snap", r.tipping_by_snap}};
  // The landing predicted from the tipping-point shape (null: it does not tip on the ramp).
  out["landing"] = nullptr;
  if (r.landing) {
    out["landing"] = {{"tipping_edge", r.landing->tipping_edge},
                      {"landing_nodes", r.landing->landing_nodes},
                      {"closed", r.landing->landing_is_closed_face},
                      {"rotation_angle", JsonNumber(r.landing->rotation_angle)},
                      {"com_ground_displacement", {JsonNumber(r.landing->com_ground_displacement.x()),
                                                   JsonNumber(r.landing->com_ground_displacement.y())}}};
  }
  out["robustness"] = {{"bound", JsonNumber(r.robust_bound)},
                       {"corner_score", JsonNumber(r.robust_corner_score)},
                       {"samples", r.robust_samples},
                       {"p95", JsonNumber(r.robust_p95)},
                       {"valid_p95", JsonNumber(r.robust_valid_p95)},
                       {"median", JsonNumber(r.robust_median)},
                       {"worst", JsonNumber(r.robust_worst)},
                       {"same_edge_fraction", JsonNumber(r.robust_same_edge_fraction)},
                       {"valid_fraction", JsonNumber(r.robust_valid_fraction)},
                       {"linearisation_error", JsonNumber(r.robust_linearisation_error)}};
  out["cable_stroke"] = {{"min_length", JsonNumber(r.min_cable_length)},
                         {"max_length", JsonNumber(r.max_cable_length)},
                         {"min_length_over_rest", JsonNumber(r.min_length_over_rest)},
                         {"max_length_over_rest", JsonNumber(r.max_length_over_rest)},
                         {"path", nullptr}};
  // Along the ramp (with the reachability check): the shortest and longest cable over its
  // accepted points, which cable and at which λ.
  if (r.path_min_cable >= 0) {
    out["cable_stroke"]["path"] = {
        {"min_length", JsonNumber(r.path_min_cable_length)},
        {"min_cable", r.path_min_cable},
        {"min_fraction", JsonNumber(r.path_min_cable_fraction)},
        {"max_length", JsonNumber(r.path_max_cable_length)},
        {"max_cable", r.path_max_cable},
        {"max_fraction", JsonNumber(r.path_max_cable_fraction)},
        {"min_length_over_rest", JsonNumber(r.path_min_length_over_rest)},
        {"max_length_over_rest", JsonNumber(r.path_max_length_over_rest)}};
  }
  // With gravity, or weightless under the landing masses; a weightless check without them
  // says why not ("note").
  if (r.viability_checked) {
    out["checks"]["viability"] = true;
    out["viability"] = {{"viable", r.viable},
                        {"nodes", std::vector<int>(r.viability_nodes.begin(), r.viability_nodes.end())},
                        {"message", r.viability_message},
                        {"masses", r.viability_masses},
                        {"total_mass", JsonNumber(r.viability_total_mass)},
                        {"gravity", JsonNumber(r.viability_gravity)},
                        {"from_gravity_shape", r.viability_from_gravity_shape}};
  } else if (!r.viability_note.empty()) {
    out["checks"]["viability"] = false;
    out["viability"] = {{"viable", nullptr}, {"note", r.viability_note}};
  }
  return out;
}

json StepCheckOptionsJson(const StepCheckOptions& o, double min_node_height) {
  json out = {{"standing", o.check_standing},
              {"reachability", o.check_reachability},
              {"robustness", o.check_robustness},
              {"min_node_height", JsonNumber(min_node_height)},
              {"branch_tolerance", o.branch_tolerance},
              {"min_stability_margin", o.min_stability_margin},
              {"min_rod_gap", JsonNumber(o.min_rod_gap)},
              {"min_cable_length", JsonNumber(o.min_cable_length)},
              {"max_cable_length", JsonNumber(o.max_cable_length)},
              {"from_state", o.start.actuation.size() > 0 ? "given" : "zero actuation"},
              {"actuator_error", o.robustness.actuator_error},
              {"stiffness_error", o.robustness.stiffness_error},
              {"rest_length_error", o.robustness.rest_length_error},
              {"robust_samples", o.robustness.samples},
              {"landing", o.landing.has_value()},
              {"landing_masses", o.landing ? json(o.landing->description) : json(nullptr)},
              {"landing_note", o.landing_note}};
  if (o.robustness.samples > 0) out["robust_seed"] = o.robustness.seed;
  return out;
}

}  // namespace tensegrity
