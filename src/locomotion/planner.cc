#include "locomotion/planner.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <queue>
#include <stdexcept>
#include <string>
#include <tuple>

#include "formfind/internal/format.h"

namespace tensegrity::locomotion {

namespace {
std::string Num(double value) { return internal::FormatNumber(value, 6); }  // as %g
}  // namespace

const char* ToString(PlanTermination termination) {
  switch (termination) {
    case PlanTermination::kReached: return "reached";
    case PlanTermination::kExpansionLimit: return "expansion_limit";
  }
  return "unknown";
}

bool PlanOptions::IsValid(const FaceGraph& graph, std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = "plan: " + m;
    return false;
  };
  const int n = static_cast<int>(graph.faces.size());
  if (start_face < -1 || start_face >= n) {
    return fail("start_face = " + std::to_string(start_face) + "; must be -1 or a hull face 0.." +
                std::to_string(n - 1));
  }
  for (int k = 0; k < 2; ++k) {
    if (!std::isfinite(goal(k))) {
      return fail(std::string("goal ") + (k == 0 ? "x" : "y") + " = " + Num(goal(k)) +
                  " m; must be finite");
    }
    if (!std::isfinite(start_position(k))) {
      return fail(std::string("start position ") + (k == 0 ? "x" : "y") + " = " +
                  Num(start_position(k)) + " m; must be finite");
    }
  }
  if (!std::isfinite(start_heading)) {
    return fail("start_heading = " + Num(start_heading) + " rad; must be finite");
  }
  if (!std::isnan(tolerance) && !(tolerance > 0 && std::isfinite(tolerance))) {
    return fail("tolerance = " + Num(tolerance) + " m; must be finite and > 0 (or NaN: default)");
  }
  if (max_expansions < 1) return fail("max_expansions = " + std::to_string(max_expansions) + "; must be >= 1");
  if (!(position_resolution > 0) || !std::isfinite(position_resolution)) {
    return fail("position_resolution = " + Num(position_resolution) + " m; must be finite and > 0");
  }
  if (!(heading_resolution > 0) || !std::isfinite(heading_resolution)) {
    return fail("heading_resolution = " + Num(heading_resolution) + " rad; must be finite and > 0");
  }
  return true;
}

Eigen::Vector2d GoalFromDirection(const Eigen::Vector2d& from, double direction_rad, double distance) {
  if (!std::isfinite(direction_rad)) {
    throw std::invalid_argument("plan: direction = " + Num(direction_rad) + " rad; must be finite");
  }
  if (!std::isfinite(distance) || distance < 0) {
    throw std::invalid_argument("plan: distance = " + Num(distance) + " m; must be finite and >= 0");
  }
  if (!from.allFinite()) throw std::invalid_argument("plan: start position must be finite");
  return from + distance * Eigen::Vector2d(std::cos(direction_rad), std::sin(direction_rad));
}

std::array<Eigen::Vector2d, 3> Footprint(const FaceGraph& graph, const RobotState& state) {
  std::array<Eigen::Vector2d, 3> out;
  for (int k = 0; k < 3; ++k) {
    const int node = graph.faces[state.face].nodes[k];
    out[k] = state.pose.Apply(graph.frames[state.face].ToGround(graph.shape.col(node)).head<2>());
  }
  return out;
}

Plan PlanSteps(const FaceGraph& graph, const PlanOptions& options) {
  std::string why;
  if (!options.IsValid(graph, &why)) throw std::invalid_argument(why);
  Plan plan;
  int start_face = options.start_face;
  if (start_face < 0) {
    start_face = 0;
    for (std::size_t f = 0; f < graph.faces.size(); ++f) {
      if (graph.faces[f].closed) {
        start_face = static_cast<int>(f);
        break;
      }
    }
  }
  plan.start.face = start_face;
  plan.start.pose.translation = options.start_position;
  plan.start.pose.angle = std::remainder(options.start_heading, 2 * M_PI);
  plan.start_footprint = Footprint(graph, plan.start);
  plan.goal = options.goal;
  plan.longest_roll = graph.LongestRoll();
  plan.tolerance = std::isnan(options.tolerance) ? 0.5 * plan.longest_roll : options.tolerance;
  const double L = plan.longest_roll;
  const double tol = plan.tolerance;

  struct Node {
    RobotState state;
    int parent = -1;
    int edge = -1;  // edge rolled over from the parent
    int g = 0;
  };
  std::vector<Node> nodes;
  auto distance = [&](const RobotState& s) { return (s.pose.translation - plan.goal).norm(); };
  // reach[n]: the farthest any sequence of at most n rolls (n <= kBlock) moves the CoM, from any
  // face. A plan of n = q kBlock + r steps moves it at most q reach[kBlock] + reach[r] (the
  // triangle inequality over blocks), so the fewest n with that >= d - tol is a lower bound on the
  // steps left: admissible. (It is not consistent, so states are reopened when reached cheaper.)
  constexpr int kBlock = 8;
  std::array<double, kBlock + 1> reach{};
  {
    std::vector<std::pair<int, Pose2>> layer;
    for (std::size_t f = 0; f < graph.faces.size(); ++f) layer.push_back({static_cast<int>(f), Pose2{}});
    for (int n = 1; n <= kBlock; ++n) {
      std::vector<std::pair<int, Pose2>> next;
      next.reserve(3 * layer.size());
      reach[n] = reach[n - 1];
      for (const auto& [face, pose] : layer) {
        for (int e = 0; e < 3; ++e) {
          const Pose2 p = pose.Compose(graph.rolls[face][e].motion);
          reach[n] = std::max(reach[n], p.translation.norm());
          next.push_back({graph.rolls[face][e].to, p});
        }
      }
      layer = std::move(next);
    }
  }
  (void)L;
  auto heuristic = [&](double d) {
    const double need = d - tol;
    if (need <= 0) return 0;
    const int blocks = static_cast<int>(std::floor(need / reach[kBlock]));
    double covered = blocks * reach[kBlock];
    int n = blocks * kBlock;
    int r = 0;
    while (covered + reach[r] < need - 1e-12) ++r;  // r <= kBlock: reach[kBlock] covers the rest
    return n + r;
  };
  using Key = std::tuple<int, long long, long long, long long>;
  auto key = [&](const RobotState& s) {
    return Key{s.face, std::llround(s.pose.translation.x() / options.position_resolution),
               std::llround(s.pose.translation.y() / options.position_resolution),
               std::llround(std::remainder(s.pose.angle, 2 * M_PI) / options.heading_resolution)};
  };
  // Queue entries: (f, distance, insertion index).
  using Entry = std::tuple<int, double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
  std::map<Key, int> best_g;  // fewest steps found to each state
  nodes.push_back(Node{.state = plan.start});
  best_g[key(plan.start)] = 0;
  open.push({heuristic(distance(plan.start)), distance(plan.start), 0});
  int goal_node = -1;
  while (!open.empty()) {
    const auto [f, d, index] = open.top();
    open.pop();
    const Node current = nodes[index];
    if (best_g[key(current.state)] < current.g) continue;  // reached cheaper since
    if (d <= tol) {
      goal_node = index;
      break;
    }
    if (plan.expansions >= options.max_expansions) break;
    ++plan.expansions;
    for (int e = 0; e < 3; ++e) {
      const Roll& roll = graph.rolls[current.state.face][e];
      Node next;
      next.state.face = roll.to;
      next.state.pose = current.state.pose.Compose(roll.motion);
      next.parent = index;
      next.edge = e;
      next.g = current.g + 1;
      const Key next_key = key(next.state);
      const auto found = best_g.find(next_key);
      if (found != best_g.end() && found->second <= next.g) continue;
      best_g[next_key] = next.g;
      const double dn = distance(next.state);
      nodes.push_back(next);
      open.push({next.g + heuristic(dn), dn, static_cast<int>(nodes.size()) - 1});
    }
  }
  if (goal_node < 0) {
    plan.termination = PlanTermination::kExpansionLimit;
    return plan;
  }
  plan.termination = PlanTermination::kReached;
  plan.final_error = distance(nodes[goal_node].state);
  std::vector<int> chain;
  for (int k = goal_node; nodes[k].parent >= 0; k = nodes[k].parent) chain.push_back(k);
  for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
    const Node& node = nodes[*it];
    const Node& parent = nodes[node.parent];
    PlannedStep step;
    step.face = parent.state.face;
    step.edge = node.edge;
    step.landing_face = node.state.face;
    step.from_closed = graph.faces[step.face].closed;
    step.to_closed = graph.faces[step.landing_face].closed;
    step.before = parent.state;
    step.after = node.state;
    step.footprint = Footprint(graph, node.state);
    plan.steps.push_back(step);
  }
  return plan;
}

}  // namespace tensegrity::locomotion
