#include "simulate/step_simulation.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <cmath>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/internal/format.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Centre of mass of the rods (uniform) and the point masses at the nodes.
Eigen::Vector3d WeightedCenterOfMass(const Structure& structure, const Positions& positions,
                                     const std::vector<double>& node_masses) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double mass = 0;
  for (const Rod& rod : structure.rods()) {
    sum += rod.mass * 0.5 * (positions.col(rod.node_a) + positions.col(rod.node_b));
    mass += rod.mass;
  }
  for (size_t i = 0; i < node_masses.size(); ++i) {
    sum += node_masses[i] * positions.col(static_cast<int>(i));
    mass += node_masses[i];
  }
  return mass > 0 ? Eigen::Vector3d(sum / mass) : CenterOfMass(structure, positions);
}

// Signed distance of p's ground projection from the line through a and b (ground projections),
// positive on the side of `inside`.
double GroundEdgeDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                          const Eigen::Vector3d& inside, const Eigen::Vector3d& p) {
  const Eigen::Vector2d a2 = a.head<2>(), b2 = b.head<2>();
  const Eigen::Vector2d direction = (b2 - a2).normalized();
  Eigen::Vector2d normal(-direction.y(), direction.x());
  if (normal.dot(inside.head<2>() - a2) < 0) normal = -normal;
  return normal.dot(p.head<2>() - a2);
}

}  // namespace

const char* ToString(StepSimulationTermination termination) {
  switch (termination) {
    case StepSimulationTermination::kAtRest: return "at_rest";
    case StepSimulationTermination::kTimeLimit: return "time_limit";
    case StepSimulationTermination::kUnstable: return "unstable";
    case StepSimulationTermination::kStartNotAtRest: return "start_not_at_rest";
  }
  return "?";
}

bool StepSimulationOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& what) {
    if (why != nullptr) *why = what;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto nonnegative = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!nonnegative(ramp_time)) return fail("ramp_time = " + internal::FormatNumber(ramp_time, 6) + " s; must be finite and >= 0");
  if (!(std::isfinite(time_limit) && time_limit > ramp_time)) {
    return fail("time_limit = " + internal::FormatNumber(time_limit, 6) + " s; must be finite and > ramp_time (" +
                internal::FormatNumber(ramp_time, 6) + " s)");
  }
  if (!positive(settle_time_limit)) {
    return fail("settle_time_limit = " + internal::FormatNumber(settle_time_limit, 6) + " s; must be finite and > 0");
  }
  if (!nonnegative(gravity)) return fail("gravity = " + internal::FormatNumber(gravity, 6) + " m/s^2; must be finite and >= 0");
  if (!positive(contact_height)) {
    return fail("contact_height = " + internal::FormatNumber(contact_height, 6) + " m; must be finite and > 0");
  }
  if (!positive(lift_height)) return fail("lift_height = " + internal::FormatNumber(lift_height, 6) + " m; must be finite and > 0");
  if (!positive(rest_speed)) return fail("rest_speed = " + internal::FormatNumber(rest_speed, 6) + " m/s; must be finite and > 0");
  if (!positive(rest_kinetic_energy_per_kg)) {
    return fail("rest_kinetic_energy_per_kg = " + internal::FormatNumber(rest_kinetic_energy_per_kg, 6) +
                " J/kg; must be finite and > 0");
  }
  if (!positive(rest_duration)) {
    return fail("rest_duration = " + internal::FormatNumber(rest_duration, 6) + " s; must be finite and > 0");
  }
  if (!positive(sample_interval)) {
    return fail("sample_interval = " + internal::FormatNumber(sample_interval, 6) + " s; must be finite and > 0");
  }
  if (integrator == MujocoIntegrator::kRk4) {
    return fail("integrator = rk4: the step simulation needs euler or implicit (mj_step1/2)");
  }
  std::string model_why;
  if (!StepModelOptions(*this).IsValid(&model_why)) return fail(model_why);
  return true;
}

MujocoModelOptions StepModelOptions(const StepSimulationOptions& options) {
  return {.integrator = options.integrator,
          .time_step = options.time_step,
          .joint = RodJoint::kSlideBall,
          .translational_damping_rate = options.translational_damping_rate,
          .rotational_damping_rate = options.rotational_damping_rate,
          .cable_damping_ratio = options.cable_damping_ratio,
          .gravity = Eigen::Vector3d(0, 0, -options.gravity),
          .contacts = true,
          .ground = true,
          .ground_friction = options.ground_friction,
          .rod_friction = options.rod_friction,
          .contact_time_constant = options.contact_time_constant,
          .contact_damping_ratio = options.contact_damping_ratio,
          .node_masses = options.node_masses,
          .solver_iterations = options.solver_iterations};
}

Positions PlaceOnFace(const Structure& structure, const Positions& shape, int support_face,
                      const std::vector<double>& node_masses) {
  const int num_faces = static_cast<int>(structure.closed_faces().size());
  if (support_face < 0 || support_face >= num_faces) {
    throw std::invalid_argument("support face " + std::to_string(support_face) +
                                ": must be a closed face index in [0, " + std::to_string(num_faces) +
                                ")");
  }
  return PlaceOnTriangle(structure, shape, structure.closed_faces()[support_face].nodes,
                         node_masses);
}

Positions PlaceOnTriangle(const Structure& structure, const Positions& shape,
                          const std::array<int, 3>& nodes, const std::vector<double>& node_masses) {
  if (shape.rows() != 3 || shape.cols() != structure.num_nodes() || !shape.allFinite()) {
    throw std::invalid_argument("start shape: must be 3 x " + std::to_string(structure.num_nodes()) +
                                " and finite");
  }
  for (int node : nodes) {
    if (node < 0 || node >= structure.num_nodes()) {
      throw std::invalid_argument("support triangle node " + std::to_string(node) +
                                  ": must be in [0, " + std::to_string(structure.num_nodes()) + ")");
    }
  }
  const std::string name = "support triangle n" + std::to_string(nodes[0]) + "-n" +
                           std::to_string(nodes[1]) + "-n" + std::to_string(nodes[2]);
  const Eigen::Vector3d a = shape.col(nodes[0]), b = shape.col(nodes[1]), c = shape.col(nodes[2]);
  const Eigen::Vector3d com = WeightedCenterOfMass(structure, shape, node_masses);
  Eigen::Vector3d normal = (b - a).cross(c - a);
  if (!(normal.norm() > 0)) {
    throw std::invalid_argument(name + ": its three nodes are collinear in the start shape");
  }
  normal.normalize();
  if (normal.dot(com - a) > 0) normal = -normal;  // outward: away from the centre of mass
  const Eigen::Matrix3d rotation =
      Eigen::Quaterniond::FromTwoVectors(normal, Eigen::Vector3d(0, 0, -1)).toRotationMatrix();
  Positions placed = rotation * shape;
  const Eigen::Vector3d placed_com = rotation * com;
  // The face's nodes at the height of their rods' radius (all three are at one height now).
  double face_height = 0, face_radius = 0;
  for (int k = 0; k < 3; ++k) {
    face_height += placed(2, nodes[k]) / 3;
    face_radius += CapsuleRadius(structure.rod(structure.RodOfNode(nodes[k]))) / 3;
  }
  const Eigen::Vector3d shift(-placed_com.x(), -placed_com.y(), face_radius - face_height);
  placed.colwise() += shift;
  return placed;
}

std::string StepSimulationResult::BriefReport() const {
  std::ostringstream os;
  os << ToString(termination);
  if (!valid()) {
    os << ": " << message;
    return os.str();
  }
  if (tipped) {
    os << ", tipped over edge n" << tipping_edge[0] << "-n" << tipping_edge[1] << " at t = "
       << tipping_time << " s";
  } else {
    os << ", did not tip";
  }
  os << ", rests on n" << rest_face_nodes[0] << "-n" << rest_face_nodes[1] << "-n"
     << rest_face_nodes[2];
  if (rest_face >= 0) os << " (closed face " << rest_face << ")";
  if (!std::isnan(rest_time)) os << " from t = " << rest_time << " s";
  os << ", height " << rest_height << " m, deepest rod-rod contact " << max_rod_penetration << " m";
  return os.str();
}

bool RestsOnlyOn(const std::vector<int>& contact_nodes, const std::array<int, 3>& face) {
  return std::set<int>(contact_nodes.begin(), contact_nodes.end()) ==
         std::set<int>(face.begin(), face.end());
}

double PenetrationLimit(const Structure& structure, double max_penetration) {
  if (!std::isnan(max_penetration)) return max_penetration;
  double limit = std::numeric_limits<double>::infinity();
  for (const Rod& rod : structure.rods()) limit = std::min(limit, rod.radius);
  return limit;
}

StepSimulationResult SimulateStep(const Structure& structure, const Eigen::VectorXd& start_actuation,
                                  const Eigen::VectorXd& step_actuation, int support_face,
                                  const StepSimulationOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("step simulation: " + why);
  ValidateActuation(structure, start_actuation);
  ValidateActuation(structure, step_actuation);
  const int num_faces = static_cast<int>(structure.closed_faces().size());
  if (support_face < 0 || support_face >= num_faces) {
    throw std::invalid_argument("support face " + std::to_string(support_face) +
                                ": must be a closed face index in [0, " + std::to_string(num_faces) +
                                ")");
  }
  const int n = structure.num_nodes();
  if (!options.node_masses.empty() && static_cast<int>(options.node_masses.size()) != n) {
    throw std::invalid_argument("node_masses has " + std::to_string(options.node_masses.size()) +
                                " entries; must be empty or one per node (" + std::to_string(n) +
                                ")");
  }
  if (options.predicted_face) {
    for (int node : *options.predicted_face) {
      if (node < 0 || node >= n) {
        throw std::invalid_argument("predicted face node " + std::to_string(node) +
                                    ": must be in [0, " + std::to_string(n) + ")");
      }
    }
  }
  if (options.start_positions.size() > 0 &&
      (options.start_positions.rows() != 3 || options.start_positions.cols() != n ||
       !options.start_positions.allFinite())) {
    throw std::invalid_argument("start_positions: must be 3 x " + std::to_string(n) +
                                " and finite");
  }

  StepSimulationResult result;
  result.support_face = support_face;
  const Face& face = structure.closed_faces()[support_face];
  result.support_nodes = face.nodes;
  auto finish = [&]() {
    result.wall_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    return result;
  };

  // The start shape: the weightless equilibrium of the starting actuation.
  Positions shape = options.start_positions;
  if (shape.size() == 0) {
    const DynamicRelaxation dr({.time_step = 0.02});
    const EquilibriumResult equilibrium = dr.Solve(structure, start_actuation);
    if (!equilibrium.converged()) {
      result.termination = StepSimulationTermination::kStartNotAtRest;
      result.message = "the weightless equilibrium of the starting actuation was not found: " +
                       equilibrium.BriefReport();
      return finish();
    }
    shape = equilibrium.positions;
  }
  const Positions placed = PlaceOnFace(structure, shape, support_face, options.node_masses);
  std::vector<double> contact_level(n);  // height at which node i touches the ground
  for (int i = 0; i < n; ++i) contact_level[i] = CapsuleRadius(structure.rod(structure.RodOfNode(i)));
  for (int i = 0; i < n; ++i) {
    if (placed(2, i) < contact_level[i] - 1e-9) {
      result.termination = StepSimulationTermination::kStartNotAtRest;
      result.message = "face " + std::to_string(support_face) +
                       " is not a support face of the start shape: node " + std::to_string(i) +
                       " would be below the ground";
      return finish();
    }
  }

  MujocoCableModel model(structure, placed, StepModelOptions(options));
  model.Reset();
  const double dt = options.time_step;
  const double mass = model.total_mass();
  const int rest_steps = std::max(1, static_cast<int>(std::ceil(options.rest_duration / dt)));
  const int sample_every = std::max(1, static_cast<int>(std::lround(options.sample_interval / dt)));
  Positions x(3, n);

  // One step: forces and kinematics of the current state (mj_step1), checks, then integration.
  // Returns false (and sets the result) when MuJoCo warned or the state is not finite.
  double speed = 0, kinetic_energy = 0;
  auto evaluate = [&]() -> bool {
    ++result.steps;
    if (model.Step1AndSample(&x, &speed, &kinetic_energy, &result.message)) return true;
    result.termination = StepSimulationTermination::kUnstable;
    return false;
  };
  auto still = [&]() {
    return speed < options.rest_speed && kinetic_energy < options.rest_kinetic_energy_per_kg * mass;
  };
  auto touches = [&](int i) { return x(2, i) <= contact_level[i] + options.contact_height; };
  auto lifted = [&](int i) {
    return x(2, i) > contact_level[i] + options.contact_height + options.lift_height;
  };

  // Settling under the starting actuation.
  model.SetActuation(start_actuation);
  int still_steps = 0;
  for (;;) {
    if (!evaluate()) return finish();
    for (int k = 0; k < 3; ++k) {
      if (lifted(face.nodes[k])) {
        result.termination = StepSimulationTermination::kStartNotAtRest;
        result.message = "node " + std::to_string(face.nodes[k]) + " of support face " +
                         std::to_string(support_face) +
                         " lifted off while settling under the starting actuation";
        result.final_positions = x;
        return finish();
      }
    }
    still_steps = still() ? still_steps + 1 : 0;
    if (still_steps >= rest_steps) break;
    if (model.time() >= options.settle_time_limit) {
      result.termination = StepSimulationTermination::kStartNotAtRest;
      result.message = "not at rest on support face " + std::to_string(support_face) + " after " +
                       internal::FormatNumber(options.settle_time_limit, 6) + " s of settling";
      result.final_positions = x;
      return finish();
    }
    model.Step2();
  }
  result.settle_time = model.time();
  const double t0 = model.time();

  // The ramp and the hold.
  std::array<double, 3> crossing_time = {kNaN, kNaN, kNaN};  // per face edge: last outward crossing
  std::array<double, 3> previous_distance = {kNaN, kNaN, kNaN};
  still_steps = 0;
  bool at_rest = false;
  for (int step = 0;; ++step) {
    const double t = step * dt;
    const double fraction = options.ramp_time > 0 ? std::min(1.0, t / options.ramp_time) : 1.0;
    model.SetActuation(start_actuation + fraction * (step_actuation - start_actuation));
    if (!evaluate()) return finish();
    result.max_rod_penetration = std::max(result.max_rod_penetration, model.MaxRodPenetration());
    for (int i = 0; i < n; ++i) {
      result.max_ground_penetration =
          std::max(result.max_ground_penetration, contact_level[i] - x(2, i));
    }
    const Eigen::Vector3d com = model.CenterOfMass();
    if (step % sample_every == 0) {
      result.sample_times.push_back(t);
      result.center_of_mass_path.push_back(com);
      result.node_positions.push_back(x);
      result.sample_actuation_fraction.push_back(fraction);
    }
    // The centre of mass against the support face's edges, until the first lift-off.
    if (std::isnan(result.lift_time)) {
      for (int e = 0; e < 3; ++e) {
        const int a = face.nodes[e], b = face.nodes[(e + 1) % 3], c = face.nodes[(e + 2) % 3];
        const double distance = GroundEdgeDistance(x.col(a), x.col(b), x.col(c), com);
        if (distance < 0 && !(previous_distance[e] < 0)) crossing_time[e] = t;
        previous_distance[e] = distance;
      }
      for (int k = 0; k < 3; ++k) {
        if (!lifted(face.nodes[k])) continue;
        result.lift_time = t;
        // The edge: the other two support nodes (the lowest two).
        std::array<int, 3> order = face.nodes;
        std::sort(order.begin(), order.end(), [&](int p, int q) { return x(2, p) < x(2, q); });
        result.tipping_edge = {std::min(order[0], order[1]), std::max(order[0], order[1])};
        for (int e = 0; e < 3; ++e) {
          const int a = face.nodes[e], b = face.nodes[(e + 1) % 3];
          if (std::min(a, b) == result.tipping_edge[0] && std::max(a, b) == result.tipping_edge[1]) {
            result.tipping_time = std::isnan(crossing_time[e]) ? t : crossing_time[e];
          }
        }
        break;
      }
    }
    if (!std::isnan(result.lift_time) && result.touchdown_node < 0) {
      for (int i = 0; i < n; ++i) {
        if (i == face.nodes[0] || i == face.nodes[1] || i == face.nodes[2] || !touches(i)) continue;
        result.touchdown_node = i;
        result.touchdown_time = t;
        std::array<int, 3> landing = {result.tipping_edge[0], result.tipping_edge[1], i};
        std::sort(landing.begin(), landing.end());
        result.touchdown_face_nodes = landing;
        break;
      }
    }
    if (t >= options.ramp_time) {
      still_steps = still() ? still_steps + 1 : 0;
      if (still_steps >= rest_steps) {
        at_rest = true;
        result.rest_time = t - (rest_steps - 1) * dt;
        break;
      }
    }
    if (t >= options.time_limit) break;
    model.Step2();
  }
  result.simulated_time = model.time();
  result.termination =
      at_rest ? StepSimulationTermination::kAtRest : StepSimulationTermination::kTimeLimit;
  result.message = at_rest ? "at rest" : "not at rest after " + internal::FormatNumber(options.time_limit, 6) + " s";
  if (result.sample_times.empty() || result.sample_times.back() != model.time() - t0) {
    result.sample_times.push_back(model.time() - t0);
    result.center_of_mass_path.push_back(model.CenterOfMass());
    result.node_positions.push_back(x);
    result.sample_actuation_fraction.push_back(1.0);
  }

  // The end state.
  result.final_positions = x;
  for (int i = 0; i < n; ++i) {
    if (touches(i)) result.contact_nodes.push_back(i);
  }
  std::sort(result.contact_nodes.begin(), result.contact_nodes.end(),
            [&](int p, int q) { return x(2, p) < x(2, q); });
  std::set<int> contact(result.contact_nodes.begin(), result.contact_nodes.end());
  if (result.contact_nodes.size() >= 3) {
    std::array<int, 3> lowest = {result.contact_nodes[0], result.contact_nodes[1],
                                 result.contact_nodes[2]};
    std::sort(lowest.begin(), lowest.end());
    result.rest_face_nodes = lowest;
  }
  const std::set<int> rest_set(result.rest_face_nodes.begin(), result.rest_face_nodes.end());
  for (int f = 0; f < num_faces; ++f) {
    const Face& g = structure.closed_faces()[f];
    const std::set<int> nodes(g.nodes.begin(), g.nodes.end());
    if (nodes == rest_set) result.rest_face = f;
    if (std::all_of(g.nodes.begin(), g.nodes.end(), [&](int i) { return contact.count(i) > 0; })) {
      result.faces_on_ground.push_back(f);
    }
  }
  result.tipped = !std::all_of(face.nodes.begin(), face.nodes.end(),
                               [&](int i) { return contact.count(i) > 0; });
  if (result.tipped && result.tipping_edge[0] < 0) {
    // No lift-off was seen (the node left the ground by less than lift_height): the support
    // nodes still down.
    std::vector<int> down;
    for (int i : face.nodes) {
      if (contact.count(i) > 0) down.push_back(i);
    }
    if (down.size() == 2) result.tipping_edge = {std::min(down[0], down[1]), std::max(down[0], down[1])};
  }
  if (!result.tipped) {
    result.tipping_edge = {-1, -1};
    result.tipping_time = kNaN;
    result.touchdown_node = -1;
    result.touchdown_time = kNaN;
    result.touchdown_face_nodes = {-1, -1, -1};
  }
  if (options.predicted_face) {
    const std::set<int> predicted(options.predicted_face->begin(), options.predicted_face->end());
    result.landed_on_predicted_face = RestsOnlyOn(result.contact_nodes, *options.predicted_face);
    const std::set<int> touchdown(result.touchdown_face_nodes.begin(),
                                  result.touchdown_face_nodes.end());
    result.touched_down_on_predicted_face = predicted == touchdown;
  }
  result.rest_height = x.row(2).maxCoeff();
  result.rest_center_of_mass_height = model.CenterOfMass().z();
  return finish();
}

}  // namespace tensegrity
