#include "simulate/json.h"

#include <string>
#include <vector>

#include "formfind/internal/json_fields.h"

namespace tensegrity {

using nlohmann::json;
using internal::FieldError;
using internal::JsonNumber;
using internal::ReadField;
using internal::JsonPoints;

namespace {
// A node triangle, or null when not found (-1).
json Triangle(const std::array<int, 3>& t) {
  if (t[0] < 0) return nullptr;
  return t;
}
}  // namespace

void to_json(json& j, MujocoIntegrator value) { j = ToString(value); }
void from_json(const json& j, MujocoIntegrator& value) {
  internal::ReadEnum(json{{"value", j}}, "value", &value, &MujocoIntegratorFromString);
}

void to_json(json& j, const StepSimulationOptions& o) {
  j = {{"ramp_time", JsonNumber(o.ramp_time)},
       {"time_limit", JsonNumber(o.time_limit)},
       {"settle_time_limit", JsonNumber(o.settle_time_limit)},
       {"gravity", JsonNumber(o.gravity)},
       {"ground_friction", JsonNumber(o.ground_friction)},
       {"rod_friction", JsonNumber(o.rod_friction)},
       {"node_masses", internal::JsonNumbers(o.node_masses)},
       {"integrator", ToString(o.integrator)},
       {"time_step", JsonNumber(o.time_step)},
       {"contact_time_constant", JsonNumber(o.contact_time_constant)},
       {"contact_damping_ratio", JsonNumber(o.contact_damping_ratio)},
       {"solver_iterations", o.solver_iterations},
       {"translational_damping_rate", JsonNumber(o.translational_damping_rate)},
       {"rotational_damping_rate", JsonNumber(o.rotational_damping_rate)},
       {"cable_damping_ratio", JsonNumber(o.cable_damping_ratio)},
       {"contact_height", JsonNumber(o.contact_height)},
       {"lift_height", JsonNumber(o.lift_height)},
       {"rest_speed", JsonNumber(o.rest_speed)},
       {"rest_kinetic_energy_per_kg", JsonNumber(o.rest_kinetic_energy_per_kg)},
       {"rest_duration", JsonNumber(o.rest_duration)},
       {"sample_interval", JsonNumber(o.sample_interval)},
       {"predicted_face", o.predicted_face ? json(*o.predicted_face) : json(nullptr)},
       {"start_positions", internal::JsonPoints(o.start_positions)}};
}

void from_json(const json& j, StepSimulationOptions& o) {
  internal::RequireObject(j, "step simulation options");
  ReadField(j, "ramp_time", &o.ramp_time);
  ReadField(j, "time_limit", &o.time_limit);
  ReadField(j, "settle_time_limit", &o.settle_time_limit);
  ReadField(j, "gravity", &o.gravity);
  ReadField(j, "ground_friction", &o.ground_friction);
  ReadField(j, "rod_friction", &o.rod_friction);
  ReadField(j, "node_masses", &o.node_masses);
  internal::ReadEnum(j, "integrator", &o.integrator, &MujocoIntegratorFromString);
  ReadField(j, "time_step", &o.time_step);
  ReadField(j, "contact_time_constant", &o.contact_time_constant);
  ReadField(j, "contact_damping_ratio", &o.contact_damping_ratio);
  ReadField(j, "solver_iterations", &o.solver_iterations);
  ReadField(j, "translational_damping_rate", &o.translational_damping_rate);
  ReadField(j, "rotational_damping_rate", &o.rotational_damping_rate);
  ReadField(j, "cable_damping_ratio", &o.cable_damping_ratio);
  ReadField(j, "contact_height", &o.contact_height);
  ReadField(j, "lift_height", &o.lift_height);
  ReadField(j, "rest_speed", &o.rest_speed);
  ReadField(j, "rest_kinetic_energy_per_kg", &o.rest_kinetic_energy_per_kg);
  ReadField(j, "rest_duration", &o.rest_duration);
  ReadField(j, "sample_interval", &o.sample_interval);
  if (const auto it = j.find("predicted_face"); it != j.end()) {
    if (it->is_null()) {
      o.predicted_face.reset();
    } else {
      std::vector<int> nodes;
      ReadField(j, "predicted_face", &nodes);
      if (nodes.size() != 3) {
        throw FieldError("predicted_face", internal::DescribeJson(*it) + "; must be three node indices or null");
      }
      o.predicted_face = std::array<int, 3>{nodes[0], nodes[1], nodes[2]};
    }
  }
  ReadField(j, "start_positions", &o.start_positions);
}

void to_json(json& j, const MjcfExportOptions& o) {
  j = {{"physics", o.physics},
       {"support_face", o.support_face},
       {"max_actuation", JsonNumber(o.max_actuation)}};
}

void from_json(const json& j, MjcfExportOptions& o) {
  internal::RequireObject(j, "MJCF export options");
  internal::ReadObject(j, "physics", &o.physics);
  ReadField(j, "support_face", &o.support_face);
  ReadField(j, "max_actuation", &o.max_actuation);
}

json StepSimulationRecordJson(const Structure& structure, const StepSimulationResult& r) {
  json samples = json::array();
  for (size_t k = 0; k < r.sample_times.size(); ++k) {
    samples.push_back({{"t", r.sample_times[k]},
                       {"actuation_fraction", r.sample_actuation_fraction[k]},
                       {"center_of_mass", {r.center_of_mass_path[k].x(), r.center_of_mass_path[k].y(),
                                           r.center_of_mass_path[k].z()}},
                       {"nodes", JsonPoints(r.node_positions[k])}});
  }
  json rods = json::array();
  for (const Rod& rod : structure.rods()) rods.push_back({rod.node_a, rod.node_b});
  json cables = json::array();
  for (const Cable& cable : structure.cables()) cables.push_back({cable.node_a, cable.node_b});
  return {{"termination", ToString(r.termination)},
          {"message", r.message},
          {"valid", r.valid()},
          {"support_face", r.support_face},
          {"support_nodes", r.support_nodes},
          {"settle_time_s", JsonNumber(r.settle_time)},
          {"tipped", r.tipped},
          {"tipping_edge", r.tipped ? json(r.tipping_edge) : json(nullptr)},
          {"tipping_time_s", JsonNumber(r.tipping_time)},
          {"lift_time_s", JsonNumber(r.lift_time)},
          {"touchdown_node", r.touchdown_node >= 0 ? json(r.touchdown_node) : json(nullptr)},
          {"touchdown_time_s", JsonNumber(r.touchdown_time)},
          {"touchdown_face_nodes", Triangle(r.touchdown_face_nodes)},
          {"touched_down_on_predicted_face",
           r.touched_down_on_predicted_face ? json(*r.touched_down_on_predicted_face) : json(nullptr)},
          {"rest_time_s", JsonNumber(r.rest_time)},
          {"contact_nodes", r.contact_nodes},
          {"rest_face_nodes", Triangle(r.rest_face_nodes)},
          {"rest_face", r.rest_face >= 0 ? json(r.rest_face) : json(nullptr)},
          {"faces_on_ground", r.faces_on_ground},
          {"landed_on_predicted_face",
           r.landed_on_predicted_face ? json(*r.landed_on_predicted_face) : json(nullptr)},
          {"rest_height_m", JsonNumber(r.rest_height)},
          {"rest_center_of_mass_height_m", JsonNumber(r.rest_center_of_mass_height)},
          {"final_nodes", JsonPoints(r.final_positions)},
          {"max_rod_penetration_m", r.max_rod_penetration},
          {"max_ground_penetration_m", r.max_ground_penetration},
          {"simulated_time_s", r.simulated_time},
          {"steps", r.steps},
          {"wall_time_s", JsonNumber(r.wall_time_s)},
          {"rods", rods},
          {"cables", cables},
          {"samples", samples}};
}

}  // namespace tensegrity
