#include "locomotion/planner.h"

#include <cmath>
#include <deque>
#include <map>
#include <set>
#include <stdexcept>
#include <tuple>

#include <gtest/gtest.h>

#include "optim/equilibrium_solvers.h"

namespace tensegrity::locomotion {
namespace {

const FaceGraph& Graph() {
  static const FaceGraph graph = [] {
    const Structure ball = SixStrutBall();
    auto solver = MakeEquilibriumSolver("newton");
    return BuildFaceGraph(ball, ZeroActuationShape(ball, *solver));
  }();
  return graph;
}

void ExpectConsistentPlan(const FaceGraph& g, const Plan& plan) {
  ASSERT_EQ(plan.termination, PlanTermination::kReached);
  RobotState state = plan.start;
  for (const PlannedStep& step : plan.steps) {
    EXPECT_EQ(step.face, state.face);
    EXPECT_NEAR((step.before.pose.translation - state.pose.translation).norm(), 0, 1e-12);
    EXPECT_EQ(step.landing_face, g.faces[step.face].neighbors[step.edge]);
    const Pose2 next = state.pose.Compose(g.rolls[step.face][step.edge].motion);
    EXPECT_NEAR((next.translation - step.after.pose.translation).norm(), 0, 1e-12);
    // The footprint shares the tipping edge's two ground points with the previous footprint.
    const auto before = Footprint(g, state);
    int shared = 0;
    for (const auto& p : step.footprint) {
      for (const auto& q : before) shared += (p - q).norm() < 1e-9 ? 1 : 0;
    }
    EXPECT_EQ(shared, 2);
    state = step.after;
  }
  EXPECT_NEAR((state.pose.translation - plan.goal).norm(), plan.final_error, 1e-12);
  EXPECT_LE(plan.final_error, plan.tolerance);
}

// Breadth-first search over the same states (same deduplication): the fewest steps, independently.
int FewestStepsByBreadthFirst(const FaceGraph& g, const Plan& plan, double resolution) {
  using Key = std::tuple<int, long long, long long, long long>;
  auto key = [&](const RobotState& s) {
    return Key{s.face, std::llround(s.pose.translation.x() / resolution),
               std::llround(s.pose.translation.y() / resolution),
               std::llround(std::remainder(s.pose.angle, 2 * M_PI) / resolution)};
  };
  std::deque<std::pair<RobotState, int>> queue{{plan.start, 0}};
  std::set<Key> seen{key(plan.start)};
  while (!queue.empty()) {
    auto [s, depth] = queue.front();
    queue.pop_front();
    if ((s.pose.translation - plan.goal).norm() <= plan.tolerance) return depth;
    for (int e = 0; e < 3; ++e) {
      RobotState n{g.rolls[s.face][e].to, s.pose.Compose(g.rolls[s.face][e].motion)};
      if (seen.insert(key(n)).second) queue.push_back({n, depth + 1});
    }
  }
  return -1;
}

TEST(Planner, PlanToGoalAheadReachesItInTheFewestSteps) {
  const FaceGraph& g = Graph();
  const Plan plan = PlanSteps(g, {.goal = Eigen::Vector2d(1.2, 0.0)});
  ExpectConsistentPlan(g, plan);
  EXPECT_FALSE(plan.steps.empty());
  EXPECT_GE(static_cast<double>(plan.steps.size()), (1.2 - plan.tolerance) / plan.longest_roll);
  EXPECT_EQ(static_cast<int>(plan.steps.size()), FewestStepsByBreadthFirst(g, plan, 1e-4));
}

TEST(Planner, PlanToGoalBehindReachesIt) {
  const FaceGraph& g = Graph();
  const Plan plan = PlanSteps(g, {.goal = Eigen::Vector2d(-3.0, 0.0)});
  ExpectConsistentPlan(g, plan);
  EXPECT_GE(static_cast<double>(plan.steps.size()), (3.0 - plan.tolerance) / plan.longest_roll);
  // It moves backwards: the CoM's x decreases overall.
  EXPECT_LT(plan.steps.back().after.pose.translation.x(), -3.0 + plan.tolerance);
}

TEST(Planner, PlanToGoalBehindIsAsShortAsBreadthFirstFinds) {
  const FaceGraph& g = Graph();
  const Plan plan = PlanSteps(g, {.goal = Eigen::Vector2d(-1.0, 0.4)});
  ExpectConsistentPlan(g, plan);
  EXPECT_EQ(static_cast<int>(plan.steps.size()), FewestStepsByBreadthFirst(g, plan, 1e-4));
}

TEST(Planner, GoalAtTheStartGivesAnEmptyPlan) {
  const Plan plan = PlanSteps(Graph(), {.start_position = Eigen::Vector2d(0.5, -0.25),
                                        .goal = Eigen::Vector2d(0.5, -0.25)});
  EXPECT_EQ(plan.termination, PlanTermination::kReached);
  EXPECT_TRUE(plan.steps.empty());
  EXPECT_EQ(plan.final_error, 0.0);
}

TEST(Planner, RefusesNonFiniteGoalNamingTheValueAndRule) {
  try {
    PlanSteps(Graph(), {.goal = Eigen::Vector2d(std::nan(""), 0.0)});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("goal x = nan m; must be finite"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(PlanSteps(Graph(), {.goal = Eigen::Vector2d(0.0, INFINITY)}), std::invalid_argument);
  EXPECT_THROW(GoalFromDirection(Eigen::Vector2d::Zero(), NAN, 1.0), std::invalid_argument);
  EXPECT_THROW(GoalFromDirection(Eigen::Vector2d::Zero(), 0.0, -1.0), std::invalid_argument);
}

TEST(Planner, GivesUpAtTheExpansionLimit) {
  const Plan plan = PlanSteps(Graph(), {.goal = Eigen::Vector2d(5.0, 0.0), .max_expansions = 3});
  EXPECT_EQ(plan.termination, PlanTermination::kExpansionLimit);
  EXPECT_TRUE(plan.steps.empty());
}

}  // namespace
}  // namespace tensegrity::locomotion
