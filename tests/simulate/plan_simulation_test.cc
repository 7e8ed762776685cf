// A short plan (locomotion/planner.h) from the step library simulated in MuJoCo step after step.

#include "simulate/plan_simulation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "formfind/atomic_file.h"
#include "locomotion/face_graph.h"
#include "locomotion/planner.h"
#include "locomotion/step_library.h"
#include "locomotion/symmetry.h"
#include "optim/equilibrium_solvers.h"

namespace tensegrity {
namespace {

namespace loco = tensegrity::locomotion;

// The six-strut ball with light rods (0.3 kg: the step checks' weightless scores still predict
// the tipping, docs/architecture.md) and its locomotion setup; the library is
// `tensegrity step-library --model six-strut` (seed 1) stored under tests/data/simulate.
struct Locomotion {
  Structure ball = SixStrutBall({.rod_mass = 0.3});
  loco::FaceGraph graph;
  loco::SymmetryGroup group;
  std::vector<loco::TransitionClass> classes;
  loco::StepLibrary library;
};

const Locomotion& Six() {
  static const Locomotion setup = [] {
    Locomotion s;
    const auto solver = MakeEquilibriumSolver("newton");
    s.graph = loco::BuildFaceGraph(s.ball, loco::ZeroActuationShape(s.ball, *solver));
    s.group = loco::ComputeSymmetryGroup(s.ball, s.graph);
    s.classes = loco::TransitionClasses(s.graph, s.group);
    s.library = loco::StepLibraryFromJson(
        nlohmann::json::parse(ReadFile(std::string(TENSEGRITY_TEST_DATA_DIR) +
                                       "/simulate/step_library_six_strut.json")),
        s.ball.num_cables(), static_cast<int>(s.classes.size()));
    return s;
  }();
  return setup;
}

PlanSimulationInput InputOf(const Locomotion& s, const loco::Plan& plan) {
  return PlanSimulationInputOf(s.graph, s.group, s.classes, s.library, plan);
}

class ShortPlan : public ::testing::TestWithParam<Eigen::Vector2d> {};

TEST_P(ShortPlan, EveryStepLandsOnItsPlannedFaceWithEachRampFromTheLastState) {
  const Locomotion& s = Six();
  const loco::Plan plan = loco::PlanSteps(s.graph, {.goal = GetParam()});
  ASSERT_EQ(plan.termination, loco::PlanTermination::kReached);
  ASSERT_GE(plan.steps.size(), 1u);
  ASSERT_LE(plan.steps.size(), 2u);
  const PlanSimulationResult r = SimulatePlan(s.ball, InputOf(s, plan));
  ASSERT_EQ(r.termination, PlanSimulationTermination::kCompleted) << r.BriefReport();
  EXPECT_EQ(r.landed_as_planned, static_cast<int>(plan.steps.size()));
  EXPECT_LT(r.alignment_residual, 0.01);
  for (const SimulatedStep& step : r.steps) {
    EXPECT_TRUE(step.tipped_over_planned_edge);
    EXPECT_TRUE(step.landed_as_planned);
    EXPECT_LT(step.position_error, 0.1);  // a step is about 0.3 m
    EXPECT_LT(std::abs(step.heading_error), 0.3);
    EXPECT_GT(step.tipping_fraction, 0.0);
    EXPECT_LT(step.tipping_fraction, 1.0);  // held at the tipping point, before the full forces
  }
  EXPECT_LT(r.final_error, plan.longest_roll);
}

INSTANTIATE_TEST_SUITE_P(AheadAndBehind, ShortPlan,
                         ::testing::Values(Eigen::Vector2d(0.44, 0.07), Eigen::Vector2d(-0.3, 0.0)));

TEST(PlanSimulation, HoldingTheClosedToOpenStepAfterLandingRollsOnToAnotherFace) {
  // The cause the relaxation after lift-off removes: the library's closed -> open step, held, has
  // its CoM outside the landing face and rolls on.
  const Locomotion& s = Six();
  const loco::Plan plan = loco::PlanSteps(s.graph, {.goal = Eigen::Vector2d(0.44, 0.07)});
  ASSERT_FALSE(plan.steps.empty());
  ASSERT_TRUE(plan.steps[0].from_closed);
  const PlanSimulationResult r = SimulatePlan(s.ball, InputOf(s, plan), {.relax_time = -1});
  EXPECT_EQ(r.termination, PlanSimulationTermination::kMissed) << r.BriefReport();
  ASSERT_EQ(r.steps.size(), 1u);
  EXPECT_TRUE(r.steps[0].tipped_over_planned_edge);
  EXPECT_FALSE(r.steps[0].landed_as_planned);
}

TEST(PlanSimulation, ReplanningGetsTheSimulatedStateAfterEveryLandedStep) {
  const Locomotion& s = Six();
  const loco::Plan plan = loco::PlanSteps(s.graph, {.goal = Eigen::Vector2d(0.44, 0.07)});
  PlanSimulationInput input = InputOf(s, plan);
  ASSERT_GE(input.steps.size(), 2u);
  input.steps.resize(2);  // two steps: one replanning call between steps (keeps the test short)
  const PlanSimulationResult open_loop = SimulatePlan(s.ball, input);
  // A replanner that keeps the original plan: called once per landed step with that step's
  // simulated state, and the run is the open-loop one.
  std::vector<std::array<int, 3>> faces;
  std::vector<Eigen::Vector2d> positions;
  std::vector<double> headings;
  PlanSimulationOptions keep;
  keep.replan = [&](const std::array<int, 3>& face, const Eigen::Vector2d& com, double heading,
                    std::vector<PlannedStepInput>* steps) {
    faces.push_back(face);
    positions.push_back(com);
    headings.push_back(heading);
    steps->assign(input.steps.begin() + static_cast<long>(faces.size()), input.steps.end());
    return true;
  };
  const PlanSimulationResult kept = SimulatePlan(s.ball, input, keep);
  ASSERT_EQ(kept.termination, PlanSimulationTermination::kCompleted) << kept.BriefReport();
  ASSERT_EQ(faces.size(), input.steps.size());
  for (std::size_t k = 0; k < faces.size(); ++k) {
    EXPECT_EQ(faces[k], input.steps[k].landing_nodes);
    EXPECT_EQ(positions[k], kept.steps[k].center_of_mass);
    EXPECT_EQ(headings[k], kept.steps[k].heading);
  }
  EXPECT_EQ(kept.final_center_of_mass, open_loop.final_center_of_mass);
  // A replanner that finds no plan stops the run after the first step.
  PlanSimulationOptions none;
  none.replan = [](const std::array<int, 3>&, const Eigen::Vector2d&, double,
                   std::vector<PlannedStepInput>*) { return false; };
  const PlanSimulationResult stopped = SimulatePlan(s.ball, input, none);
  EXPECT_EQ(stopped.termination, PlanSimulationTermination::kMissed);
  EXPECT_EQ(stopped.steps.size(), 1u);
}

// The contact limit of `--verify dynamics` (the thinnest rod's radius) per step and overall: the
// same run judged with a limit below its deepest contact flags the steps beyond it, and only the
// verdict on the contacts changes.
TEST(PlanSimulation, StepsWhoseContactsPenetrateBeyondTheLimitAreFlaggedPerStepAndOverall) {
  const Locomotion& s = Six();
  const loco::Plan plan = loco::PlanSteps(s.graph, {.goal = Eigen::Vector2d(0.44, 0.07)});
  PlanSimulationInput input = InputOf(s, plan);
  ASSERT_GE(input.steps.size(), 2u);
  input.steps.resize(2);
  const PlanSimulationResult r = SimulatePlan(s.ball, input);
  ASSERT_EQ(r.termination, PlanSimulationTermination::kCompleted) << r.BriefReport();
  ASSERT_EQ(r.steps.size(), 2u);
  EXPECT_EQ(r.max_penetration, 0.00635);
  EXPECT_TRUE(r.contacts_hold) << r.BriefReport();
  EXPECT_EQ(r.steps_beyond_penetration, 0);
  double ground = 0, rod = 0;
  for (const SimulatedStep& step : r.steps) {
    EXPECT_TRUE(step.contacts_hold);
    EXPECT_GT(step.max_ground_penetration, 0.0);  // rods rest on the ground: some penetration
    EXPECT_LE(step.max_ground_penetration, r.max_penetration);
    EXPECT_LE(step.max_rod_penetration, r.max_penetration);
    EXPECT_EQ(step.end_actuation.size(), s.ball.num_cables());  // the next ramp's start
    ground = std::max(ground, step.max_ground_penetration);
    rod = std::max(rod, step.max_rod_penetration);
  }
  EXPECT_EQ(r.max_ground_penetration, ground);
  EXPECT_EQ(r.max_rod_penetration, rod);

  // Between the two steps' deepest contacts: the deeper step alone is beyond it.
  const double a = std::max(r.steps[0].max_ground_penetration, r.steps[0].max_rod_penetration);
  const double b = std::max(r.steps[1].max_ground_penetration, r.steps[1].max_rod_penetration);
  ASSERT_NE(a, b);
  PlanSimulationOptions strict;
  strict.max_penetration = 0.5 * (a + b);
  const PlanSimulationResult judged = SimulatePlan(s.ball, input, strict);
  EXPECT_EQ(judged.max_penetration, strict.max_penetration);
  EXPECT_FALSE(judged.contacts_hold);
  EXPECT_EQ(judged.steps_beyond_penetration, 1);
  EXPECT_EQ(judged.steps[0].contacts_hold, a < b);
  EXPECT_EQ(judged.steps[1].contacts_hold, b < a);
  EXPECT_EQ(judged.landed_as_planned, r.landed_as_planned);  // the same physics
  EXPECT_EQ(judged.final_center_of_mass, r.final_center_of_mass);
  EXPECT_NE(judged.BriefReport().find("MuJoCo contacts of 1 step penetrate deeper than"),
            std::string::npos)
      << judged.BriefReport();

  for (double limit : {0.0, -1e-3, std::numeric_limits<double>::infinity()}) {
    PlanSimulationOptions bad;
    bad.max_penetration = limit;
    std::string why;
    EXPECT_FALSE(bad.IsValid(&why)) << limit;
    EXPECT_NE(why.find("max_penetration"), std::string::npos) << why;
    EXPECT_THROW(SimulatePlan(s.ball, input, bad), std::invalid_argument);
  }
}

TEST(PlanSimulation, RejectsAStepThatDoesNotStartWhereThePreviousOneLanded) {
  const Locomotion& s = Six();
  const loco::Plan plan = loco::PlanSteps(s.graph, {.goal = Eigen::Vector2d(0.44, 0.07)});
  PlanSimulationInput input = InputOf(s, plan);
  ASSERT_GE(input.steps.size(), 1u);
  input.steps[0].support_nodes = input.steps[0].landing_nodes;
  try {
    SimulatePlan(s.ball, input);
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("step 1"), std::string::npos) << e.what();
  }
  input = InputOf(s, plan);
  input.steps[0].forces(3) = std::nan("");
  EXPECT_THROW(SimulatePlan(s.ball, input), std::invalid_argument);
  EXPECT_THROW(SimulatePlan(s.ball, InputOf(s, plan), {.relax_time = INFINITY}),
               std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
