#include "simulate/plan_simulation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

#include "formfind/dynamic_relaxation.h"
#include "formfind/internal/format.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

std::string Nodes(const std::array<int, 3>& t) {
  return "n" + std::to_string(t[0]) + "-n" + std::to_string(t[1]) + "-n" + std::to_string(t[2]);
}

bool SameSet(const std::array<int, 3>& a, const std::array<int, 3>& b) {
  return std::set<int>(a.begin(), a.end()) == std::set<int>(b.begin(), b.end());
}

// The planar rigid motion p -> rotation p + translation.
struct Planar {
  Eigen::Matrix2d rotation = Eigen::Matrix2d::Identity();
  Eigen::Vector2d translation = Eigen::Vector2d::Zero();
  double angle = 0.0;
  Eigen::Vector2d operator()(const Eigen::Vector3d& p) const {
    return rotation * p.head<2>() + translation;
  }
};

// Least-squares rigid motion (no reflection) taking `from` onto `to` (2-D Kabsch).
Planar Fit(const std::array<Eigen::Vector2d, 3>& from, const std::array<Eigen::Vector2d, 3>& to) {
  Eigen::Vector2d cf = Eigen::Vector2d::Zero(), ct = Eigen::Vector2d::Zero();
  for (int k = 0; k < 3; ++k) {
    cf += from[k] / 3;
    ct += to[k] / 3;
  }
  double dot = 0, cross = 0;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector2d p = from[k] - cf, q = to[k] - ct;
    dot += p.dot(q);
    cross += p.x() * q.y() - p.y() * q.x();
  }
  Planar out;
  out.angle = std::atan2(cross, dot);
  out.rotation << std::cos(out.angle), -std::sin(out.angle), std::sin(out.angle),
      std::cos(out.angle);
  out.translation = ct - out.rotation * cf;
  return out;
}

}  // namespace

const char* ToString(PlanSimulationTermination termination) {
  switch (termination) {
    case PlanSimulationTermination::kCompleted: return "completed";
    case PlanSimulationTermination::kMissed: return "missed";
    case PlanSimulationTermination::kStepNotAtRest: return "step_not_at_rest";
    case PlanSimulationTermination::kUnstable: return "unstable";
    case PlanSimulationTermination::kStartNotAtRest: return "start_not_at_rest";
  }
  return "?";
}

bool PlanSimulationInput::IsValid(const Structure& structure, std::string* why) const {
  auto fail = [&](const std::string& what) {
    if (why != nullptr) *why = "plan simulation: " + what;
    return false;
  };
  const int n = structure.num_nodes();
  auto triangle = [&](const std::array<int, 3>& t, const std::string& name) -> bool {
    for (int node : t) {
      if (node < 0 || node >= n) {
        return fail(name + " node " + std::to_string(node) + ": must be in [0, " +
                    std::to_string(n) + ")");
      }
    }
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      return fail(name + " " + Nodes(t) + ": must be three distinct nodes");
    }
    return true;
  };
  if (!triangle(start_nodes, "start face")) return false;
  for (int k = 0; k < 3; ++k) {
    if (!start_footprint[k].allFinite()) {
      return fail("start footprint point " + std::to_string(k) + " is not finite");
    }
  }
  if (!goal.allFinite()) return fail("goal is not finite");
  if (start_actuation.size() != 0 && start_actuation.size() != structure.num_cables()) {
    return fail("start actuation has " + std::to_string(start_actuation.size()) +
                " entries; must be empty or one per cable (" +
                std::to_string(structure.num_cables()) + ")");
  }
  for (std::size_t k = 0; k < steps.size(); ++k) {
    const PlannedStepInput& s = steps[k];
    const std::string name = "step " + std::to_string(k + 1);
    if (s.forces.size() != structure.num_cables()) {
      return fail(name + ": forces has " + std::to_string(s.forces.size()) +
                  " entries; must be one per cable (" + std::to_string(structure.num_cables()) +
                  ")");
    }
    if (!triangle(s.support_nodes, name + " support face")) return false;
    if (!triangle(s.landing_nodes, name + " landing face")) return false;
    for (int node : s.tipping_edge) {
      if (std::find(s.support_nodes.begin(), s.support_nodes.end(), node) ==
          s.support_nodes.end()) {
        return fail(name + ": tipping edge node " + std::to_string(node) +
                    " is not on its support face " + Nodes(s.support_nodes));
      }
    }
    if (!s.center_of_mass.allFinite() || !std::isfinite(s.heading)) {
      return fail(name + ": planned centre of mass or heading is not finite");
    }
    const std::array<int, 3>& before = k == 0 ? start_nodes : steps[k - 1].landing_nodes;
    if (!SameSet(before, s.support_nodes)) {
      return fail(name + ": stands on " + Nodes(s.support_nodes) +
                  ", but the plan leaves it on " + Nodes(before));
    }
  }
  return true;
}

PlanSimulationInput PlanSimulationInputOf(const locomotion::FaceGraph& graph,
                                          const locomotion::SymmetryGroup& group,
                                          const std::vector<locomotion::TransitionClass>& classes,
                                          const locomotion::StepLibrary& library,
                                          const locomotion::Plan& plan) {
  PlanSimulationInput input;
  input.start_nodes = graph.faces[plan.start.face].nodes;
  input.start_footprint = plan.start_footprint;
  input.goal = plan.goal;
  for (const locomotion::PlannedStep& step : plan.steps) {
    const auto& face = graph.faces[step.face];
    input.steps.push_back(
        {.forces = locomotion::StepForces(library, group, classes, step.face, step.edge),
         .support_nodes = face.nodes,
         .tipping_edge = {face.nodes[step.edge], face.nodes[(step.edge + 1) % 3]},
         .landing_nodes = graph.faces[step.landing_face].nodes,
         .center_of_mass = step.after.pose.translation,
         .heading = step.after.pose.angle});
  }
  return input;
}

bool PlanSimulationOptions::IsValid(std::string* why) const {
  if (!std::isfinite(relax_time)) {
    if (why != nullptr) *why = "relax_time = " + internal::FormatNumber(relax_time, 6) + " s; must be finite";
    return false;
  }
  if (!std::isnan(max_penetration) && !(std::isfinite(max_penetration) && max_penetration > 0)) {
    if (why != nullptr) {
      *why = "max_penetration = " + internal::FormatNumber(max_penetration, 4) +
             " m; must be NaN (the thinnest rod's radius) or finite and > 0";
    }
    return false;
  }
  return step.IsValid(why);
}

std::string PlanSimulationResult::BriefReport() const {
  std::ostringstream os;
  os << ToString(termination) << ": " << landed_as_planned << " of " << planned_steps
     << " steps landed as planned (" << steps.size() << " simulated), final error "
     << final_error << " m";
  if (!message.empty()) os << "; " << message;
  if (!contacts_hold) {
    os << "; MuJoCo contacts of " << steps_beyond_penetration << " step"
       << (steps_beyond_penetration == 1 ? "" : "s") << " penetrate deeper than "
       << internal::FormatNumber(max_penetration, 3) << " m (up to "
       << internal::FormatNumber(max_ground_penetration, 3) << " m into the ground, "
       << internal::FormatNumber(max_rod_penetration, 3)
       << " m rod into rod): the contact model is too soft for this weight, those steps' paths are "
          "not trusted";
  }
  return os.str();
}

PlanSimulationResult SimulatePlan(const Structure& structure, const PlanSimulationInput& input,
                                  const PlanSimulationOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("plan simulation: " + why);
  if (!input.IsValid(structure, &why)) throw std::invalid_argument(why);
  const StepSimulationOptions& o = options.step;
  const int n = structure.num_nodes();
  if (!o.node_masses.empty() && static_cast<int>(o.node_masses.size()) != n) {
    throw std::invalid_argument("plan simulation: node_masses has " +
                                std::to_string(o.node_masses.size()) +
                                " entries; must be empty or one per node (" + std::to_string(n) +
                                ")");
  }
  const Eigen::VectorXd start_actuation = input.start_actuation.size() == 0
                                              ? Eigen::VectorXd::Zero(structure.num_cables())
                                              : input.start_actuation;
  ValidateActuation(structure, start_actuation);
  for (const PlannedStepInput& s : input.steps) ValidateActuation(structure, s.forces);

  PlanSimulationResult result;
  result.planned_steps = static_cast<int>(input.steps.size());
  result.plan = input.steps;
  result.max_penetration = PenetrationLimit(structure, options.max_penetration);
  // A simulated step's contacts against the limit, into the overall ones.
  auto note_contacts = [&](SimulatedStep* step) {
    step->contacts_hold = step->max_ground_penetration <= result.max_penetration &&
                          step->max_rod_penetration <= result.max_penetration;
    result.max_rod_penetration = std::max(result.max_rod_penetration, step->max_rod_penetration);
    result.max_ground_penetration =
        std::max(result.max_ground_penetration, step->max_ground_penetration);
    if (!step->contacts_hold) {
      result.contacts_hold = false;
      ++result.steps_beyond_penetration;
    }
  };
  auto finish = [&]() {
    result.wall_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    return result;
  };

  Positions shape = o.start_positions;
  if (shape.size() == 0) {
    const DynamicRelaxation dr({.time_step = 0.02});
    const EquilibriumResult equilibrium = dr.Solve(structure, start_actuation);
    if (!equilibrium.converged()) {
      result.termination = PlanSimulationTermination::kStartNotAtRest;
      result.message = "the weightless equilibrium of the starting actuation was not found: " +
                       equilibrium.BriefReport();
      return finish();
    }
    shape = equilibrium.positions;
  }
  const Positions placed = PlaceOnTriangle(structure, shape, input.start_nodes, o.node_masses);
  std::vector<double> contact_level(n);
  for (int i = 0; i < n; ++i) contact_level[i] = CapsuleRadius(structure.rod(structure.RodOfNode(i)));
  for (int i = 0; i < n; ++i) {
    if (placed(2, i) < contact_level[i] - 1e-9) {
      result.termination = PlanSimulationTermination::kStartNotAtRest;
      result.message = "the start face " + Nodes(input.start_nodes) +
                       " is not a hull face of the start shape: node " + std::to_string(i) +
                       " would be below the ground";
      return finish();
    }
  }

  MujocoCableModel model(structure, placed, StepModelOptions(o));
  model.Reset();
  const double dt = o.time_step;
  const double mass = model.total_mass();
  const int rest_steps = std::max(1, static_cast<int>(std::ceil(o.rest_duration / dt)));
  const int sample_every = std::max(1, static_cast<int>(std::lround(o.sample_interval / dt)));
  Positions x(3, n);
  double speed = 0, kinetic_energy = 0;
  auto evaluate = [&]() -> bool {
    if (model.Step1AndSample(&x, &speed, &kinetic_energy, &result.message)) return true;
    result.termination = PlanSimulationTermination::kUnstable;
    return false;
  };
  auto still = [&]() {
    return speed < o.rest_speed && kinetic_energy < o.rest_kinetic_energy_per_kg * mass;
  };
  auto touches = [&](int i) { return x(2, i) <= contact_level[i] + o.contact_height; };
  auto lifted = [&](int i) { return x(2, i) > contact_level[i] + o.contact_height + o.lift_height; };

  // Settling on the start face under the starting actuation.
  model.SetActuation(start_actuation);
  for (int still_steps = 0;;) {
    if (!evaluate()) return finish();
    for (int node : input.start_nodes) {
      if (lifted(node)) {
        result.termination = PlanSimulationTermination::kStartNotAtRest;
        result.message = "node " + std::to_string(node) + " of the start face lifted off while " +
                         "settling under the starting actuation";
        return finish();
      }
    }
    still_steps = still() ? still_steps + 1 : 0;
    if (still_steps >= rest_steps) break;
    if (model.time() >= o.settle_time_limit) {
      result.termination = PlanSimulationTermination::kStartNotAtRest;
      result.message = "not at rest on the start face after " + internal::FormatNumber(o.settle_time_limit, 6) + " s";
      return finish();
    }
    model.Step2();
  }
  // The simulation's ground plane onto the plan's world.
  std::array<Eigen::Vector2d, 3> settled;
  for (int k = 0; k < 3; ++k) settled[k] = x.col(input.start_nodes[k]).head<2>();
  const Planar world = Fit(settled, input.start_footprint);
  result.alignment_residual = 0;
  for (int k = 0; k < 3; ++k) {
    result.alignment_residual =
        std::max(result.alignment_residual,
                 (world(x.col(input.start_nodes[k])) - input.start_footprint[k]).norm());
  }
  const double t0 = model.time();
  result.termination = PlanSimulationTermination::kCompleted;
  result.final_center_of_mass = world(model.CenterOfMass());

  Eigen::VectorXd previous = start_actuation;
  const Eigen::VectorXd rest_actuation = start_actuation;
  std::vector<PlannedStepInput> plan_steps = input.steps;  // replanning rewrites the tail
  for (std::size_t k = 0; k < plan_steps.size(); ++k) {
    const PlannedStepInput planned = plan_steps[k];
    SimulatedStep step;
    bool at_rest = false;
    for (int j = 0, still_steps = 0;; ++j) {
      const double t = j * dt;
      double fraction = o.ramp_time > 0 ? std::min(1.0, t / o.ramp_time) : 1.0;
      if (options.hold_at_tipping && !std::isnan(step.tipping_fraction)) {
        fraction = step.tipping_fraction;
      }
      Eigen::VectorXd actuation = previous + fraction * (planned.forces - previous);
      if (options.relax_time >= 0 && !std::isnan(step.lift_time)) {
        // Relaxing to the rest actuation after the lift-off.
        const double relaxed =
            options.relax_time > 0 ? std::min(1.0, (t - step.lift_time) / options.relax_time) : 1.0;
        actuation = (1 - relaxed) * actuation + relaxed * rest_actuation;
      }
      model.SetActuation(actuation);
      if (!evaluate()) {
        note_contacts(&step);
        result.steps.push_back(step);
        result.plan = plan_steps;
        return finish();
      }
      step.max_rod_penetration = std::max(step.max_rod_penetration, model.MaxRodPenetration());
      for (int i = 0; i < n; ++i) {
        step.max_ground_penetration =
            std::max(step.max_ground_penetration, contact_level[i] - x(2, i));
      }
      if (j % sample_every == 0) {
        result.sample_times.push_back(model.time() - t0);
        result.center_of_mass_path.push_back(world(model.CenterOfMass()));
        result.sample_step.push_back(static_cast<int>(k));
      }
      if (std::isnan(step.tipping_time)) {
        // The CoM's ground projection against the support triangle's edges (ground projections).
        const Eigen::Vector3d com = model.CenterOfMass();
        for (int e = 0; e < 3; ++e) {
          const Eigen::Vector2d a = x.col(planned.support_nodes[e]).head<2>();
          const Eigen::Vector2d b = x.col(planned.support_nodes[(e + 1) % 3]).head<2>();
          const Eigen::Vector2d c = x.col(planned.support_nodes[(e + 2) % 3]).head<2>();
          const Eigen::Vector2d direction = (b - a).normalized();
          Eigen::Vector2d inward(-direction.y(), direction.x());
          if (inward.dot(c - a) < 0) inward = -inward;
          if (inward.dot(com.head<2>() - a) < 0) {
            step.tipping_time = t;
            step.tipping_fraction = fraction;
            break;
          }
        }
      }
      if (std::isnan(step.lift_time)) {
        for (int node : planned.support_nodes) {
          if (!lifted(node)) continue;
          step.lift_time = t;
          std::vector<int> down;
          for (int other : planned.support_nodes) {
            if (other != node) down.push_back(other);
          }
          step.tipping_edge = {std::min(down[0], down[1]), std::max(down[0], down[1])};
          break;
        }
      }
      const bool relaxing = options.relax_time >= 0 && !std::isnan(step.lift_time);
      if (relaxing ? t >= step.lift_time + options.relax_time
                   : (t >= o.ramp_time ||
                      (options.hold_at_tipping && !std::isnan(step.tipping_time)))) {
        still_steps = still() ? still_steps + 1 : 0;
        if (still_steps >= rest_steps) {
          at_rest = true;
          step.rest_time = t - (rest_steps - 1) * dt;
          break;
        }
      }
      if (t >= o.time_limit) break;
      model.Step2();
    }
    step.termination =
        at_rest ? StepSimulationTermination::kAtRest : StepSimulationTermination::kTimeLimit;
    std::vector<int> contact;
    for (int i = 0; i < n; ++i) {
      if (touches(i)) contact.push_back(i);
    }
    std::sort(contact.begin(), contact.end(), [&](int p, int q) { return x(2, p) < x(2, q); });
    if (contact.size() >= 3) {
      step.rest_face_nodes = {contact[0], contact[1], contact[2]};
      std::sort(step.rest_face_nodes.begin(), step.rest_face_nodes.end());
    }
    const std::array<int, 2> planned_edge = {
        std::min(planned.tipping_edge[0], planned.tipping_edge[1]),
        std::max(planned.tipping_edge[0], planned.tipping_edge[1])};
    step.tipped_over_planned_edge = step.tipping_edge == planned_edge;
    step.contacts = static_cast<int>(contact.size());
    step.landed_as_planned = RestsOnlyOn(contact, planned.landing_nodes);
    step.center_of_mass = world(model.CenterOfMass());
    step.position_error = (step.center_of_mass - planned.center_of_mass).norm();
    if (step.landed_as_planned) {
      const Eigen::Vector3d edge = x.col(planned.landing_nodes[1]) - x.col(planned.landing_nodes[0]);
      const Eigen::Vector2d direction = world.rotation * edge.head<2>();
      step.heading = std::atan2(direction.y(), direction.x());
      step.heading_error = std::remainder(step.heading - planned.heading, 2 * M_PI);
    }
    result.final_center_of_mass = step.center_of_mass;
    note_contacts(&step);
    previous = model.actuation();
    step.end_actuation = previous;
    result.steps.push_back(step);
    const std::string name = "step " + std::to_string(k + 1);
    if (!at_rest) {
      result.termination = PlanSimulationTermination::kStepNotAtRest;
      result.message = name + " not at rest " + internal::FormatNumber(o.time_limit, 6) + " s after its ramp started";
      break;
    }
    if (step.landed_as_planned) {
      ++result.landed_as_planned;
      if (options.replan) {
        std::vector<PlannedStepInput> rest;
        if (!options.replan(planned.landing_nodes, step.center_of_mass, step.heading, &rest)) {
          result.termination = PlanSimulationTermination::kMissed;
          result.message = name + ": replanning from where it landed found no plan";
          break;
        }
        plan_steps.resize(k + 1);
        plan_steps.insert(plan_steps.end(), rest.begin(), rest.end());
        result.planned_steps = static_cast<int>(plan_steps.size());
        std::string why;
        PlanSimulationInput check = input;
        check.steps = plan_steps;
        if (!check.IsValid(structure, &why)) throw std::invalid_argument("replanned: " + why);
      }
    } else {
      const std::string miss =
          name + " rests on " + Nodes(step.rest_face_nodes) +
          (step.contacts > 3 ? " (" + std::to_string(step.contacts) + " nodes on the ground)" : "") +
          ", planned " + Nodes(planned.landing_nodes);
      if (result.message.empty()) result.message = miss;
      if (options.stop_at_first_miss) {
        result.termination = PlanSimulationTermination::kMissed;
        break;
      }
    }
  }
  result.plan = plan_steps;
  result.final_error = (result.final_center_of_mass - input.goal).norm();
  result.simulated_time = model.time();
  return finish();
}

}  // namespace tensegrity
