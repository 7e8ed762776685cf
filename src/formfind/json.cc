#include "formfind/json.h"

#include <stdexcept>

#include "formfind/internal/json_fields.h"

namespace tensegrity {

using nlohmann::json;
using internal::JsonNumber;
using internal::JsonNumbers;
using internal::JsonPoints;
using internal::JsonVector;
using internal::OptionalJson;
using internal::ReadEnum;
using internal::ReadField;
using internal::ReadObject;

namespace {

// Reads a bare enum value (not a key of an object) through the same rule as ReadEnum.
template <typename Enum>
void EnumFromJson(const json& j, Enum& value, Enum (*from_string)(const std::string&)) {
  ReadEnum(json{{"value", j}}, "value", &value, from_string);
}

}  // namespace

Stability StabilityFromString(const std::string& name) {
  for (auto s : {Stability::kNotComputed, Stability::kStable, Stability::kUnstable}) {
    if (name == ToString(s)) return s;
  }
  throw std::invalid_argument("stability '" + name + "': unknown; must be not_computed, stable or unstable");
}

void to_json(json& j, RodConstraint value) { j = ToString(value); }
void from_json(const json& j, RodConstraint& value) { EnumFromJson(j, value, &RodConstraintFromString); }
void to_json(json& j, MassScheme value) { j = ToString(value); }
void from_json(const json& j, MassScheme& value) { EnumFromJson(j, value, &MassSchemeFromString); }
void to_json(json& j, EquilibriumTermination value) { j = ToString(value); }
void from_json(const json& j, EquilibriumTermination& value) {
  EnumFromJson(j, value, &EquilibriumTerminationFromString);
}
void to_json(json& j, Stability value) { j = ToString(value); }
void from_json(const json& j, Stability& value) { EnumFromJson(j, value, &StabilityFromString); }

// ---------------------------------------------------------------------------------------------
// Options.

void to_json(json& j, const DynamicRelaxationOptions& o) {
  j = {{"time_step", JsonNumber(o.time_step)},
       {"nodal_mass", JsonNumber(o.nodal_mass)},
       {"residual_tolerance", JsonNumber(o.residual_tolerance)},
       {"max_iterations", o.max_iterations},
       {"back_step", o.back_step},
       {"rod_constraint", ToString(o.rod_constraint)},
       {"mass_scheme", ToString(o.mass_scheme)},
       {"mass_safety_factor", JsonNumber(o.mass_safety_factor)}};
}

void from_json(const json& j, DynamicRelaxationOptions& o) {
  internal::RequireObject(j, "dynamic relaxation options");
  ReadField(j, "time_step", &o.time_step);
  ReadField(j, "nodal_mass", &o.nodal_mass);
  ReadField(j, "force_tolerance", &o.residual_tolerance);  // the name before residual_tolerance
  ReadField(j, "residual_tolerance", &o.residual_tolerance);
  ReadField(j, "max_iterations", &o.max_iterations);
  ReadField(j, "back_step", &o.back_step);
  ReadEnum(j, "rod_constraint", &o.rod_constraint, &RodConstraintFromString);
  ReadEnum(j, "mass_scheme", &o.mass_scheme, &MassSchemeFromString);
  ReadField(j, "mass_safety_factor", &o.mass_safety_factor);
}

void to_json(json& j, const SolveOptions& o) {
  j = {{"start", JsonPoints(o.start)},
       {"record_trace", o.record_trace},
       {"time_limit_s", JsonNumber(o.time_limit_s)}};
}

void from_json(const json& j, SolveOptions& o) {
  internal::RequireObject(j, "solve options");
  ReadField(j, "start", &o.start);
  ReadField(j, "record_trace", &o.record_trace);
  ReadField(j, "time_limit_s", &o.time_limit_s, std::numeric_limits<double>::infinity());
}

void to_json(json& j, const EvaluationOptions& o) {
  j = {{"support_face", OptionalJson(o.support_face)}, {"target_edge", OptionalJson(o.target_edge)}};
}

void from_json(const json& j, EvaluationOptions& o) {
  internal::RequireObject(j, "evaluation options");
  ReadField(j, "support_face", &o.support_face);
  ReadField(j, "target_edge", &o.target_edge);
}

void to_json(json& j, const SixStrutOptions& o) {
  j = {{"rod_length", JsonNumber(o.rod_length)},
       {"rest_length", JsonNumber(o.rest_length)},
       {"stiffness", JsonNumber(o.stiffness)},
       {"rod_mass", JsonNumber(o.rod_mass)},
       {"rod_radius", JsonNumber(o.rod_radius)}};
}

void from_json(const json& j, SixStrutOptions& o) {
  internal::RequireObject(j, "six-strut options");
  ReadField(j, "rod_length", &o.rod_length);
  ReadField(j, "rest_length", &o.rest_length);
  ReadField(j, "stiffness", &o.stiffness);
  ReadField(j, "rod_mass", &o.rod_mass);
  ReadField(j, "rod_radius", &o.rod_radius);
}

void to_json(json& j, const PrismOptions& o) {
  j = {{"num_struts", o.num_struts},
       {"radius", JsonNumber(o.radius)},
       {"height", JsonNumber(o.height)},
       {"rest_length_ratio", JsonNumber(o.rest_length_ratio)},
       {"stiffness", JsonNumber(o.stiffness)},
       {"rod_mass", JsonNumber(o.rod_mass)},
       {"rod_radius", JsonNumber(o.rod_radius)}};
}

void from_json(const json& j, PrismOptions& o) {
  internal::RequireObject(j, "prism options");
  ReadField(j, "num_struts", &o.num_struts);
  ReadField(j, "radius", &o.radius);
  ReadField(j, "height", &o.height);
  ReadField(j, "rest_length_ratio", &o.rest_length_ratio);
  ReadField(j, "stiffness", &o.stiffness);
  ReadField(j, "rod_mass", &o.rod_mass);
  ReadField(j, "rod_radius", &o.rod_radius);
}

void to_json(json& j, const TowerOptions& o) {
  j = {{"num_stages", o.num_stages},
       {"num_struts", o.num_struts},
       {"radius", JsonNumber(o.radius)},
       {"height", JsonNumber(o.height)},
       {"overlap", JsonNumber(o.overlap)},
       {"rest_length_ratio", JsonNumber(o.rest_length_ratio)},
       {"stiffness", JsonNumber(o.stiffness)},
       {"rod_mass", JsonNumber(o.rod_mass)},
       {"rod_radius", JsonNumber(o.rod_radius)}};
}

void from_json(const json& j, TowerOptions& o) {
  internal::RequireObject(j, "tower options");
  ReadField(j, "num_stages", &o.num_stages);
  ReadField(j, "num_struts", &o.num_struts);
  ReadField(j, "radius", &o.radius);
  ReadField(j, "height", &o.height);
  ReadField(j, "overlap", &o.overlap);
  ReadField(j, "rest_length_ratio", &o.rest_length_ratio);
  ReadField(j, "stiffness", &o.stiffness);
  ReadField(j, "rod_mass", &o.rod_mass);
  ReadField(j, "rod_radius", &o.rod_radius);
}

void to_json(json& j, const NtrtLoadOptions& o) {
  j = {{"length_scale", JsonNumber(o.length_scale)},
       {"y_up_to_z_up", o.y_up_to_z_up},
       {"stiffness", OptionalJson(o.stiffness)},
       {"pretension", OptionalJson(o.pretension)},
       {"rest_length", OptionalJson(o.rest_length)},
       {"rod_mass", OptionalJson(o.rod_mass)},
       {"rod_radius", OptionalJson(o.rod_radius)},
       {"end_cap_mass", OptionalJson(o.end_cap_mass)},
       {"actuator_mass", OptionalJson(o.actuator_mass)}};
}

void from_json(const json& j, NtrtLoadOptions& o) {
  internal::RequireObject(j, "NTRT load options");
  ReadField(j, "length_scale", &o.length_scale);
  ReadField(j, "y_up_to_z_up", &o.y_up_to_z_up);
  ReadField(j, "stiffness", &o.stiffness);
  ReadField(j, "pretension", &o.pretension);
  ReadField(j, "rest_length", &o.rest_length);
  ReadField(j, "rod_mass", &o.rod_mass);
  ReadField(j, "rod_radius", &o.rod_radius);
  ReadField(j, "end_cap_mass", &o.end_cap_mass);
  ReadField(j, "actuator_mass", &o.actuator_mass);
}

void to_json(json& j, const ModelLoadOptions& o) {
  j = {{"six_strut", o.six_strut}, {"prism", o.prism}, {"ntrt", o.ntrt}};
}

void from_json(const json& j, ModelLoadOptions& o) {
  internal::RequireObject(j, "model load options");
  ReadObject(j, "six_strut", &o.six_strut);
  ReadObject(j, "prism", &o.prism);
  ReadObject(j, "ntrt", &o.ntrt);
}

// ---------------------------------------------------------------------------------------------
// Results.

void to_json(json& j, const EquilibriumTrace& t) {
  j = {{"kinetic_energy", JsonNumbers(t.kinetic_energy)},
       {"force_sum", JsonNumbers(t.force_sum)},
       {"peaks", t.peaks}};
}

void from_json(const json& j, EquilibriumTrace& t) {
  internal::RequireObject(j, "trace");
  ReadField(j, "kinetic_energy", &t.kinetic_energy);
  ReadField(j, "force_sum", &t.force_sum);
  ReadField(j, "peaks", &t.peaks);
}

void to_json(json& j, const EquilibriumResult& r) {
  j = {{"termination", ToString(r.termination)},
       {"message", r.message},
       {"converged", r.converged()},
       {"nodes", JsonPoints(r.positions)},
       {"iterations", r.iterations},
       {"energy_peaks", r.energy_peaks},
       {"residual", JsonNumber(r.residual)},
       {"max_rod_length_error", JsonNumber(r.max_rod_length_error)},
       {"max_rod_length_error_during_run", JsonNumber(r.max_rod_length_error_during_run)},
       {"stability", ToString(r.stability)},
       {"cable_lengths", JsonVector(r.cable_lengths)},
       {"cable_tensions", JsonVector(r.cable_tensions)},
       {"rod_compressions", JsonVector(r.rod_compressions)},
       {"external_forces", JsonPoints(r.external_forces)},
       {"wall_time_s", JsonNumber(r.wall_time_s)}};
  if (r.trace) j["trace"] = *r.trace;
}

void from_json(const json& j, EquilibriumResult& r) {
  internal::RequireObject(j, "equilibrium");
  ReadEnum(j, "termination", &r.termination, &EquilibriumTerminationFromString);
  ReadField(j, "message", &r.message);
  ReadField(j, "nodes", &r.positions);
  ReadField(j, "iterations", &r.iterations);
  ReadField(j, "energy_peaks", &r.energy_peaks);
  ReadField(j, "residual", &r.residual);
  ReadField(j, "max_rod_length_error", &r.max_rod_length_error);
  ReadField(j, "max_rod_length_error_during_run", &r.max_rod_length_error_during_run);
  ReadEnum(j, "stability", &r.stability, &StabilityFromString);
  ReadField(j, "cable_lengths", &r.cable_lengths);
  ReadField(j, "cable_tensions", &r.cable_tensions);
  ReadField(j, "rod_compressions", &r.rod_compressions);
  ReadField(j, "external_forces", &r.external_forces);
  ReadField(j, "wall_time_s", &r.wall_time_s);
  if (const auto it = j.find("trace"); it != j.end() && !it->is_null()) {
    EquilibriumTrace trace;
    ReadObject(j, "trace", &trace);
    r.trace = std::move(trace);
  } else {
    r.trace.reset();
  }
}

void to_json(json& j, const Evaluation& e) {
  const bool scored = e.face >= 0;
  j = {{"score", scored ? JsonNumber(e.score) : json(nullptr)},
       {"face", scored ? json(e.face) : json(nullptr)},
       {"edge", scored ? json(e.edge) : json(nullptr)},
       {"center_of_mass", scored ? json::array({JsonNumber(e.center_of_mass.x()),
                                                JsonNumber(e.center_of_mass.y()),
                                                JsonNumber(e.center_of_mass.z())})
                                 : json(nullptr)},
       {"distances", scored ? JsonVector(e.distances) : json(nullptr)}};
}

void from_json(const json& j, Evaluation& e) {
  internal::RequireObject(j, "evaluation");
  ReadField(j, "score", &e.score);
  e.face = -1;
  e.edge = -1;
  if (j.contains("face") && !j.at("face").is_null()) ReadField(j, "face", &e.face);
  if (j.contains("edge") && !j.at("edge").is_null()) ReadField(j, "edge", &e.edge);
  if (const auto it = j.find("center_of_mass"); it != j.end() && !it->is_null()) {
    const std::vector<double> c = internal::NumbersFromJson(*it, "center_of_mass");
    if (c.size() != 3) throw internal::FieldError("center_of_mass", internal::DescribeJson(*it) + "; must be [x, y, z]");
    e.center_of_mass = Eigen::Vector3d(c[0], c[1], c[2]);
  }
  ReadField(j, "distances", &e.distances);
}

void to_json(json& j, const RodClearance& c) {
  if (c.rod_a < 0) {
    j = nullptr;
    return;
  }
  j = {{"gap", JsonNumber(c.gap)}, {"rods", {c.rod_a, c.rod_b}}};
}

void from_json(const json& j, RodClearance& c) {
  c = RodClearance{};
  if (j.is_null()) return;
  internal::RequireObject(j, "rod_clearance");
  ReadField(j, "gap", &c.gap, std::numeric_limits<double>::infinity());
  std::vector<int> rods;
  ReadField(j, "rods", &rods);
  if (!rods.empty()) {
    if (rods.size() != 2) throw internal::FieldError("rods", "must be a pair [a, b] of rod indices");
    c.rod_a = rods[0];
    c.rod_b = rods[1];
  }
}

// ---------------------------------------------------------------------------------------------
// The model.

void to_json(json& j, const MassModel& m) {
  j = {{"end_cap_masses", JsonNumbers(m.end_cap_masses)},
       {"actuator_masses", JsonNumbers(m.actuator_masses)},
       {"gravity", {JsonNumber(m.gravity.x()), JsonNumber(m.gravity.y()), JsonNumber(m.gravity.z())}},
       {"ground_friction", JsonNumber(m.ground_friction)}};
}

void from_json(const json& j, MassModel& m) {
  internal::RequireObject(j, "mass model");
  ReadField(j, "end_cap_masses", &m.end_cap_masses);
  ReadField(j, "actuator_masses", &m.actuator_masses);
  if (j.contains("gravity")) {
    std::vector<double> g;
    ReadField(j, "gravity", &g);
    if (g.size() != 3) {
      throw internal::FieldError("gravity", std::to_string(g.size()) + " numbers; must be [gx, gy, gz] (m/s^2)");
    }
    m.gravity = Eigen::Vector3d(g[0], g[1], g[2]);
  }
  ReadField(j, "ground_friction", &m.ground_friction);
}

void to_json(json& j, const Structure& s) {
  json names;
  try {
    names = json(s.node_names());
    (void)names.dump();  // nlohmann checks UTF-8 when dumping
  } catch (const json::type_error& e) {  // 316: a name that is not valid UTF-8
    std::string what = e.what();
    if (const std::size_t end = what.find("] "); end != std::string::npos) what = what.substr(end + 2);
    throw std::invalid_argument("model: a node name cannot be written to JSON: " + what +
                                "; node names must be UTF-8 text");
  }
  json rods = json::array(), rod_lengths = json::array(), rod_masses = json::array(),
       rod_radii = json::array();
  for (const Rod& rod : s.rods()) {
    rods.push_back({rod.node_a, rod.node_b});
    rod_lengths.push_back(rod.length);
    rod_masses.push_back(rod.mass);
    rod_radii.push_back(rod.radius);
  }
  json cables = json::array(), rest_lengths = json::array(), stiffness = json::array();
  for (const Cable& cable : s.cables()) {
    cables.push_back({cable.node_a, cable.node_b});
    rest_lengths.push_back(cable.rest_length);
    stiffness.push_back(cable.stiffness);
  }
  j = {{"format", "tensegrity-model"},
       {"version", 1},
       {"node_names", std::move(names)},
       {"nodes", JsonPoints(s.initial_positions())},
       {"rods", std::move(rods)},
       {"rod_lengths", std::move(rod_lengths)},
       {"rod_masses", std::move(rod_masses)},
       {"rod_radii", std::move(rod_radii)},
       {"cables", std::move(cables)},
       {"rest_lengths", std::move(rest_lengths)},
       {"stiffness", std::move(stiffness)}};
  // The mass model only where it differs from the default (docs/masses-and-gravity.md), so that
  // files of weightless models keep their text.
  const MassModel& m = s.mass_model();
  if (!m.end_cap_masses.empty()) j["end_cap_masses"] = m.end_cap_masses;
  if (!m.actuator_masses.empty()) j["actuator_masses"] = m.actuator_masses;
  if (m.has_gravity() || m.ground_friction != MassModel().ground_friction) {
    j["gravity"] = {m.gravity.x(), m.gravity.y(), m.gravity.z()};
    j["ground_friction"] = m.ground_friction;
  }
}

json ModelRecordJson(const Structure& structure, const std::string& name) {
  json model = structure;
  model["name"] = name;
  json faces = json::array();
  for (const Face& face : structure.closed_faces()) faces.push_back(face.nodes);
  model["closed_faces"] = std::move(faces);
  return model;
}

json EquilibriumRecordJson(const Structure& structure, const Eigen::VectorXd& forces,
                           const EquilibriumResult& equilibrium, const Evaluation* evaluation,
                           const RodClearance* clearance) {
  json out = equilibrium;
  out["forces"] = JsonVector(forces);
  const Evaluation not_scored;
  const Evaluation& e = evaluation != nullptr ? *evaluation : not_scored;
  out.update(json(e));
  out["face_nodes"] = e.face >= 0 ? json(structure.closed_faces().at(e.face).nodes) : json(nullptr);
  out["rod_clearance"] = clearance != nullptr ? json(*clearance) : json(nullptr);
  Eigen::VectorXd rest(structure.num_cables());
  for (int c = 0; c < structure.num_cables(); ++c) rest[c] = structure.cable(c).rest_length;
  out["rest_lengths"] = JsonVector(rest);
  return out;
}

std::string DumpJson(const json& document) { return document.dump(1) + "\n"; }

}  // namespace tensegrity
