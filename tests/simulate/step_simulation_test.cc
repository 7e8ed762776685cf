// The MuJoCo step simulation (simulate/step_simulation.h) against the toolkit's statics and the
// weightless score's prediction, with settings short enough for CI (ramps of 0.5 s).
#include "simulate/step_simulation.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/model_json.h"
#include "formfind/structure.h"
#include "optim/grounded_statics.h"

namespace tensegrity {
namespace {

Eigen::VectorXd Forces(const std::string& name, int cables) {
  return LoadForcesJson(std::string(TENSEGRITY_TEST_DATA_DIR) + "/simulate/" + name + "_forces.json",
                        cables);
}

Eigen::VectorXd Zero(const Structure& s) { return Eigen::VectorXd::Zero(s.num_cables()); }

StepSimulationOptions Quick() {
  return {.ramp_time = 0.5, .time_limit = 10.0, .settle_time_limit = 5.0};
}

struct Prediction {
  Evaluation evaluation;
  Positions shape;
  std::array<int, 2> edge;  // sorted
};

Prediction Predict(const Structure& ball, const Eigen::VectorXd& forces) {
  const DynamicRelaxation dr({.time_step = 0.02});
  const EquilibriumResult eq = dr.Solve(ball, forces);
  EXPECT_TRUE(eq.converged());
  Prediction p{.evaluation = Evaluate(ball, eq.positions), .shape = eq.positions, .edge = {}};
  const Face& face = ball.closed_faces()[p.evaluation.face];
  const int a = face.nodes[p.evaluation.edge], b = face.nodes[(p.evaluation.edge + 1) % 3];
  p.edge = {std::min(a, b), std::max(a, b)};
  return p;
}

TEST(StepSimulation, ZeroActuationStaysOnItsFaceForRodMassesFrom20GramsTo2Kilograms) {
  for (double rod_mass : {0.02, 0.2, 2.0}) {
    SCOPED_TRACE("rod mass " + std::to_string(rod_mass) + " kg");
    const Structure ball = SixStrutBall({.rod_mass = rod_mass});
    const StepSimulationResult r = SimulateStep(ball, Zero(ball), Zero(ball), 0, Quick());
    ASSERT_EQ(r.termination, StepSimulationTermination::kAtRest) << r.message;
    EXPECT_FALSE(r.tipped);
    const std::set<int> support(r.support_nodes.begin(), r.support_nodes.end());
    const std::set<int> rest(r.rest_face_nodes.begin(), r.rest_face_nodes.end());
    EXPECT_EQ(rest, support);
    EXPECT_EQ(r.rest_face, 0);
    EXPECT_LT(r.max_rod_penetration, 3.5e-3);
    // The expanded octahedron stands on a face: its height is that of the face's opposite face
    // above it (about 0.8 × the rod length), less what gravity squeezes out of it.
    EXPECT_GT(r.rest_height, 0.3);
  }
}

TEST(StepSimulation, WeightlessRunSettlesToTheStaticsEquilibrium) {
  const Structure ball = SixStrutBall();
  const Eigen::VectorXd forces = Forces("standing", ball.num_cables());
  StepSimulationOptions options = Quick();
  options.gravity = 0;
  options.rest_speed = 1e-5;
  options.rest_kinetic_energy_per_kg = 1e-10;
  options.translational_damping_rate = 5.0;
  options.rotational_damping_rate = 5.0;
  options.time_limit = 20;
  const StepSimulationResult r = SimulateStep(ball, Zero(ball), forces, 0, options);
  ASSERT_EQ(r.termination, StepSimulationTermination::kAtRest) << r.message;
  const DynamicRelaxation dr({.time_step = 0.02, .residual_tolerance = 1e-7});
  const EquilibriumResult eq = dr.Solve(ball, forces);
  ASSERT_TRUE(eq.converged());
  EXPECT_LT(AlignedMaxDistance(eq.positions, r.final_positions), 1e-3);
}

// The statics on the ground against the physics engine: the robot settled on its face under its
// weight in MuJoCo (capsules, contact, friction 1) has the shape of the grounded equilibrium.
TEST(StepSimulation, SettledShapeOnTheGroundIsTheGroundedStaticsEquilibriumWithinMillimetres) {
  for (double rod_mass : {0.1, 0.3}) {
    SCOPED_TRACE("rod mass " + std::to_string(rod_mass) + " kg");
    const Structure ball = SixStrutBall({.rod_mass = rod_mass});
    const Eigen::VectorXd forces = Forces("standing", ball.num_cables());
    const Prediction p = Predict(ball, forces);
    StepSimulationOptions options = Quick();
    options.ramp_time = 0.0;  // the step's actuation from the start: settling only
    options.rest_speed = 1e-4;
    options.rest_kinetic_energy_per_kg = 1e-9;
    options.start_positions = p.shape;
    const StepSimulationResult r = SimulateStep(ball, forces, forces, p.evaluation.face, options);
    ASSERT_EQ(r.termination, StepSimulationTermination::kAtRest) << r.message;
    ASSERT_FALSE(r.tipped);
    MassModel masses;
    masses.gravity = Eigen::Vector3d(0, 0, -options.gravity);
    const Structure heavy = ball.WithMassModel(masses);
    for (GroundContact contact : {GroundContact::kSticking, GroundContact::kSliding}) {
      SCOPED_TRACE(ToString(contact));
      GroundedStaticsOptions statics;
      statics.support_nodes = ClosedFaceNodes(heavy, p.evaluation.face);
      statics.contact = contact;
      SolveOptions solve;
      solve.start = p.shape;
      const EquilibriumResult eq = GroundedNewtonSolver(statics).Solve(heavy, forces, solve);
      ASSERT_TRUE(eq.converged()) << eq.message;
      // Gravity changes the shape by centimetres (the weightless one is far off) ...
      EXPECT_GT(AlignedMaxDistance(p.shape, r.final_positions), 5e-3);
      // ... and the grounded statics follows it: to micrometres with sliding feet (MuJoCo's soft
      // contact lets them creep to where the tangential reactions vanish; measured 3e-6 m at
      // 0.3 kg), to millimetres with the feet held where they were placed (4e-3 m at 0.3 kg).
      EXPECT_LT(AlignedMaxDistance(eq.positions, r.final_positions),
                contact == GroundContact::kSliding ? 1e-4 : 1e-2);
    }
  }
}

// The node a rigid rotation of `shape` about the edge (a, b) on the ground brings down first: in
// the plane across the edge, each node's angle above the outward horizontal (away from `inside`)
// is the rotation that puts it on the ground; the smallest wins.
int RigidRotationTouchdown(const Positions& shape, int a, int b, int inside) {
  const Eigen::Vector3d pa = shape.col(a), axis = (shape.col(b) - pa).normalized();
  const Eigen::Vector3d up(0, 0, 1);
  Eigen::Vector3d outward = axis.cross(up).normalized();
  if (outward.dot(shape.col(inside) - pa) > 0) outward = -outward;
  const Eigen::Vector3d height = axis.cross(outward).normalized() * (axis.cross(outward).z() > 0 ? 1 : -1);
  int best = -1;
  double best_angle = 1e9;
  for (int i = 0; i < shape.cols(); ++i) {
    if (i == a || i == b || i == inside) continue;
    const Eigen::Vector3d r = shape.col(i) - pa;
    const double angle = std::atan2(r.dot(height), r.dot(outward));
    if (angle > 0 && angle < best_angle) {
      best_angle = angle;
      best = i;
    }
  }
  return best;
}

TEST(StepSimulation, StepWithAClearNegativeMarginTipsOverThePredictedEdgeAndLandsOnIt) {
  const Structure ball = SixStrutBall({.rod_mass = 0.5});
  const Eigen::VectorXd forces = Forces("tipping", ball.num_cables());
  const Prediction p = Predict(ball, forces);
  ASSERT_LT(p.evaluation.score, -0.04);
  const StepSimulationResult r = SimulateStep(ball, Zero(ball), forces, p.evaluation.face, Quick());
  ASSERT_TRUE(r.valid()) << r.message;
  EXPECT_TRUE(r.tipped);
  EXPECT_EQ(r.tipping_edge, p.edge);
  EXPECT_GT(r.tipping_time, 0.0);
  EXPECT_LE(r.tipping_time, r.lift_time);
  // It touches down on a face with the edge's two nodes: the node a rigid rotation about the edge
  // of the shape at the tipping time brings down first.
  const size_t at_tipping = static_cast<size_t>(
      std::lower_bound(r.sample_times.begin(), r.sample_times.end(), r.tipping_time) -
      r.sample_times.begin());
  ASSERT_LT(at_tipping, r.node_positions.size());
  int inside = -1;
  for (int node : r.support_nodes) {
    if (node != p.edge[0] && node != p.edge[1]) inside = node;
  }
  EXPECT_EQ(r.touchdown_node,
            RigidRotationTouchdown(r.node_positions[at_tipping], p.edge[0], p.edge[1], inside));
  const std::set<int> touchdown(r.touchdown_face_nodes.begin(), r.touchdown_face_nodes.end());
  EXPECT_EQ(touchdown.count(p.edge[0]) + touchdown.count(p.edge[1]), 2u);
  // ... and rests there or one face further (rolling on over an edge of the landing face), still
  // standing (not folded flat).
  const std::set<int> rest(r.rest_face_nodes.begin(), r.rest_face_nodes.end());
  int shared = 0;
  for (int node : touchdown) shared += static_cast<int>(rest.count(node));
  EXPECT_GE(shared, 2);
  EXPECT_GT(r.rest_height, 0.3);
  EXPECT_LT(r.max_rod_penetration, 3.5e-3);
  // The centre of mass moved out over the edge.
  EXPECT_GT((r.center_of_mass_path.back() - r.center_of_mass_path.front()).head<2>().norm(), 0.05);
}

TEST(StepSimulation, PositiveMarginShapeWithLightRodsDoesNotTip) {
  const Structure ball = SixStrutBall({.rod_mass = 0.1});
  const Eigen::VectorXd forces = Forces("standing", ball.num_cables());
  const Prediction p = Predict(ball, forces);
  ASSERT_GT(p.evaluation.score, 0.02);
  StepSimulationOptions options = Quick();
  options.predicted_face = ball.closed_faces()[p.evaluation.face].nodes;
  const StepSimulationResult r = SimulateStep(ball, Zero(ball), forces, p.evaluation.face, options);
  ASSERT_EQ(r.termination, StepSimulationTermination::kAtRest) << r.message;
  EXPECT_FALSE(r.tipped);
  ASSERT_TRUE(r.landed_on_predicted_face.has_value());
  EXPECT_TRUE(*r.landed_on_predicted_face);
  EXPECT_NE(std::find(r.faces_on_ground.begin(), r.faces_on_ground.end(), p.evaluation.face),
            r.faces_on_ground.end());
}

TEST(StepSimulation, RecordsSamplesFromTheRampStartToTheEnd) {
  const Structure ball = SixStrutBall({.rod_mass = 0.2});
  StepSimulationOptions options = Quick();
  options.sample_interval = 0.1;
  const StepSimulationResult r = SimulateStep(ball, Zero(ball), Zero(ball), 0, options);
  ASSERT_TRUE(r.valid());
  ASSERT_GE(r.sample_times.size(), 6u);
  EXPECT_EQ(r.sample_times.front(), 0.0);
  EXPECT_NEAR(r.sample_times[1], 0.1, 1e-12);
  EXPECT_EQ(r.sample_times.size(), r.center_of_mass_path.size());
  EXPECT_EQ(r.sample_times.size(), r.node_positions.size());
  EXPECT_EQ(r.node_positions.back(), r.final_positions);
  // Node heights: the support face's nodes on the ground at the start.
  for (int node : r.support_nodes) EXPECT_NEAR(r.node_positions.front()(2, node), 0.00635, 2e-3);
}

TEST(StepSimulation, RefusesBadInputNamingIt) {
  const Structure ball = SixStrutBall();
  StepSimulationOptions options;
  options.node_masses = std::vector<double>(12, 0.0);
  options.node_masses[3] = -1;
  try {
    SimulateStep(ball, Zero(ball), Zero(ball), 0, options);
    FAIL() << "negative node mass accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("node_masses[3]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(SimulateStep(ball, Zero(ball), Zero(ball), 8), std::invalid_argument);
  EXPECT_THROW(SimulateStep(ball, Zero(ball), Eigen::VectorXd::Zero(3), 0), std::invalid_argument);
  EXPECT_THROW(SimulateStep(ball, Zero(ball), Zero(ball), 0, {.ramp_time = -1}),
               std::invalid_argument);
  EXPECT_THROW(SimulateStep(ball, Zero(ball), Zero(ball), 0, {.time_step = 0}),
               std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity

namespace tensegrity {
namespace {

TEST(StepSimulation, RestsOnlyOnAFaceWhoseThreeNodesAreTheOnlyContacts) {
  EXPECT_TRUE(RestsOnlyOn({7, 2, 5}, {2, 5, 7}));       // any order
  EXPECT_FALSE(RestsOnlyOn({2, 5, 7, 9}, {2, 5, 7}));   // a fourth node down: on no face
  EXPECT_FALSE(RestsOnlyOn({2, 5}, {2, 5, 7}));         // one of its nodes is up
  EXPECT_FALSE(RestsOnlyOn({2, 5, 8}, {2, 5, 7}));      // another triangle
  EXPECT_FALSE(RestsOnlyOn({}, {-1, -1, -1}));          // no prediction, no contacts
}

// The robust LN_COBYLA answer of seed 1 (search --strategy nlopt:LN_COBYLA --objective robust
// --seed 1) with the default 1 kg rods: it does not tip but folds flat, four or more nodes down. The three
// lowest contacts form a face, yet more nodes touch the ground, so it rests on no single face
// and "landed on the predicted face" must not hold for those three nodes.
TEST(StepSimulation, BallFoldedFlatOnMoreThanThreeContactsHasNotLandedOnItsLowestFace) {
  const Structure ball = SixStrutBall();
  const Eigen::VectorXd forces = Forces("folds_flat", ball.num_cables());
  const StepSimulationResult first = SimulateStep(ball, Zero(ball), forces, 7, Quick());
  ASSERT_GT(first.contact_nodes.size(), 3u) << first.message;
  StepSimulationOptions options = Quick();
  options.predicted_face = first.rest_face_nodes;
  const StepSimulationResult r = SimulateStep(ball, Zero(ball), forces, 7, options);
  EXPECT_EQ(r.rest_face_nodes, first.rest_face_nodes);
  ASSERT_TRUE(r.landed_on_predicted_face.has_value());
  EXPECT_FALSE(*r.landed_on_predicted_face);
}

}  // namespace
}  // namespace tensegrity
