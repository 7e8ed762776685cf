#include "optim/grounded_statics.h"

#include <cmath>
#include <iostream>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "formfind/landing.h"
#include "formfind/statics.h"
#include "optim/implicit_gradient.h"
#include "optim/newton_solver.h"

namespace tensegrity {
namespace {

Structure Ball(double rod_mass, Eigen::Vector3d gravity = Eigen::Vector3d(0, 0, -9.81)) {
  MassModel m;
  m.gravity = gravity;
  return SixStrutBall({.rod_mass = rod_mass}).WithMassModel(m);
}

Eigen::VectorXd SomeForces(int seed, double high = 20.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, high);
  Eigen::VectorXd f(24);
  for (int i = 0; i < 24; ++i) f[i] = uniform(rng);
  return f;
}

GroundedStaticsOptions OnFace(const Structure& s, int face, double tolerance = 1e-10) {
  return {.support_nodes = ClosedFaceNodes(s, face), .residual_tolerance = tolerance};
}

// The weightless zero-actuation equilibrium (the expanded octahedron), a good start.
Positions ExpandedOctahedron(const Structure& s) {
  return NewtonSolver().Solve(s, Eigen::VectorXd::Zero(24)).positions;
}

TEST(GroundStatics, SymmetricStructureHasEqualReactionsSummingToWeight) {
  // The six-strut ball at zero actuation has a threefold axis through each closed face, so on a
  // closed face under gravity each support node carries a third of the weight.
  for (double rod_mass : {0.1, 1.0}) {
    const Structure ball = Ball(rod_mass);
    const GroundedNewtonSolver solver(OnFace(ball, 0));
    const EquilibriumResult r = solver.Solve(ball, Eigen::VectorXd::Zero(24));
    ASSERT_TRUE(r.converged()) << r.message;
    EXPECT_LE(r.residual, 1e-9);
    EXPECT_EQ(r.stability, Stability::kStable);
    const GroundReactions g = ComputeGroundReactions(ball, Eigen::VectorXd::Zero(24), r.positions,
                                                     solver.options().support_nodes, GroundContact::kSliding);
    const double weight = 6 * rod_mass * 9.81;
    EXPECT_NEAR(g.weight, weight, 1e-12);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(g.normal[k], weight / 3, 1e-8 * weight) << k;
    EXPECT_NEAR(g.normal.sum(), weight, 1e-9 * weight);
    EXPECT_FALSE(g.tipped);
    EXPECT_FALSE(g.below_ground);
    EXPECT_GT(g.com_height, 0.2);
    EXPECT_NEAR(g.friction_needed, 0.0, 1e-9);
    // The support nodes lie on the ground plane z = 0 and nothing is below it.
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(r.positions(2, g.nodes[k]), 0.0, 1e-12);
    EXPECT_GE(r.positions.row(2).minCoeff(), -1e-12);
  }
}

TEST(GroundStatics, ZeroGravityGivesTheWeightlessEquilibrium) {
  const Structure ball = SixStrutBall();
  const Eigen::VectorXd forces = SomeForces(3);
  const EquilibriumResult weightless = NewtonSolver().Solve(ball, forces);
  ASSERT_TRUE(weightless.converged());
  for (GroundContact contact : {GroundContact::kSliding, GroundContact::kSticking}) {
    GroundedStaticsOptions options = OnFace(ball, 2);
    options.contact = contact;
    SolveOptions start;
    start.start = weightless.positions;  // sticking holds the feet where this start has them
    for (const char* name : {"newton", "dr"}) {
      const EquilibriumResult r = MakeGroundedSolver(name, options)->Solve(ball, forces, start);
      ASSERT_TRUE(r.converged()) << name << " " << ToString(contact) << ": " << r.message;
      EXPECT_LT(AlignedMaxDistance(r.positions, weightless.positions), 1e-8) << name;
      const GroundReactions g =
          ComputeGroundReactions(ball, forces, r.positions, options.support_nodes, contact);
      EXPECT_LT(g.forces.cwiseAbs().maxCoeff(), 1e-8) << name;
      EXPECT_NEAR(Evaluate(ball, r.positions).score, Evaluate(ball, weightless.positions).score, 1e-8);
    }
  }
}

TEST(GroundStatics, NewtonAndDynamicRelaxationAgreeUnderGravity) {
  const Structure ball = Ball(1.0);
  for (int seed : {1, 2}) {
    const Eigen::VectorXd forces = SomeForces(seed);
    for (GroundContact contact : {GroundContact::kSliding, GroundContact::kSticking}) {
      GroundedStaticsOptions options = OnFace(ball, 0, 1e-8);
      options.contact = contact;
      SolveOptions start;
      start.start = ExpandedOctahedron(ball);
      const EquilibriumResult newton = GroundedNewtonSolver(options).Solve(ball, forces, start);
      const EquilibriumResult dr = GroundedDynamicRelaxation(options).Solve(ball, forces, start);
      ASSERT_TRUE(newton.converged()) << newton.message;
      ASSERT_TRUE(dr.converged()) << dr.message;
      EXPECT_LE(newton.residual, 1e-8);
      EXPECT_LE(dr.residual, 1e-8);
      // Both in the same ground frame; sliding leaves the in-plane placement free.
      EXPECT_LT(AlignedMaxDistance(newton.positions, dr.positions), 1e-6) << ToString(contact);
      if (contact == GroundContact::kSticking) {
        EXPECT_LT((newton.positions - dr.positions).cwiseAbs().maxCoeff(), 1e-6);
      }
      const GroundReactions a = ComputeGroundReactions(ball, forces, newton.positions, options.support_nodes, contact);
      const GroundReactions b = ComputeGroundReactions(ball, forces, dr.positions, options.support_nodes, contact);
      EXPECT_LT((a.forces - b.forces).cwiseAbs().maxCoeff(), 1e-5);
      // Vertical balance: the normal reactions carry the weight; in-plane reactions cancel.
      EXPECT_NEAR(a.normal.sum(), a.weight, 1e-7 * a.weight);
      EXPECT_LT((a.forces.rowwise().sum() + a.weight * a.down).norm(), 1e-7 * a.weight);
    }
  }
}

TEST(GroundStatics, NormalReactionsAreTheBarycentricCoordinatesOfTheGroundCentreOfMass) {
  // So a pulling reaction (tipped) goes with a negative score on the support face.
  const Structure ball = Ball(1.0);
  int tipped = 0, standing = 0;
  for (int seed = 1; seed <= 6; ++seed) {
    const Eigen::VectorXd forces = SomeForces(seed, 45.0);
    const GroundedNewtonSolver solver(OnFace(ball, 1));
    SolveOptions start;
    start.start = ExpandedOctahedron(ball);
    const EquilibriumResult r = solver.Solve(ball, forces, start);
    if (!r.converged()) continue;
    const GroundReactions g = ComputeGroundReactions(ball, forces, r.positions, solver.options().support_nodes,
                                                     GroundContact::kSliding);
    const Eigen::Vector3d com = CenterOfMass(ball, r.positions);
    const Eigen::Vector3d a = r.positions.col(g.nodes[0]), b = r.positions.col(g.nodes[1]),
                          c = r.positions.col(g.nodes[2]);
    auto area = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& s) {
      return ((q - p).cross(s - p)).dot(-g.down);
    };
    const double total = area(a, b, c);
    const Eigen::Vector3d bary(area(com, b, c) / total, area(a, com, c) / total, area(a, b, com) / total);
    EXPECT_LT((g.normal / g.weight - bary).cwiseAbs().maxCoeff(), 1e-8) << seed;
    const double score = Evaluate(ball, r.positions, {.support_face = 1}).score;
    EXPECT_EQ(g.tipped, score < 0) << seed << ": score " << score << ", min normal " << g.min_normal;
    (g.tipped ? tipped : standing)++;
  }
  EXPECT_GT(tipped + standing, 3);
}

TEST(GroundStatics, ZeroActuationStaysOnItsFaceForRodMassesFrom20GramsTo2Kilograms) {
  for (double rod_mass : {0.02, 0.1, 0.3, 0.6, 1.0, 2.0}) {
    const Structure ball = Ball(rod_mass);
    for (int face : {0, 5}) {
      const GroundedNewtonSolver solver(OnFace(ball, face));
      const EquilibriumResult r = solver.Solve(ball, Eigen::VectorXd::Zero(24));
      ASSERT_TRUE(r.converged()) << rod_mass << ": " << r.message;
      EXPECT_EQ(r.stability, Stability::kStable) << rod_mass;
      const GroundReactions g = ComputeGroundReactions(ball, Eigen::VectorXd::Zero(24), r.positions,
                                                       solver.options().support_nodes, GroundContact::kSliding);
      EXPECT_FALSE(g.tipped) << rod_mass;
      EXPECT_FALSE(g.below_ground) << rod_mass << ": CoM " << g.com_height << " m, lowest node " << g.min_node_height;
      EXPECT_GT(g.min_normal, 0.0) << rod_mass;
      EXPECT_GT(Evaluate(ball, r.positions, {.support_face = face}).score, 0.0) << rod_mass;
    }
  }
}

// Central differences of the score on the support face through the grounded Newton solver.
TEST(GroundedSensitivity, ScoreGradientMatchesCentralFiniteDifferences) {
  MassModel m;
  m.gravity = Eigen::Vector3d(0, 0, -9.81);
  m.end_cap_masses.assign(12, 0.05);
  m.actuator_masses.assign(24, 0.04);
  const Structure ball = SixStrutBall({.rod_mass = 0.8}).WithMassModel(m);
  const Eigen::VectorXd forces = SomeForces(4);
  for (GroundContact contact : {GroundContact::kSliding, GroundContact::kSticking}) {
    GroundedStaticsOptions options = OnFace(ball, 0, 1e-11);
    options.contact = contact;
    const GroundedNewtonSolver solver(options);
    SolveOptions start;
    start.start = ExpandedOctahedron(ball);
    const EquilibriumResult r = solver.Solve(ball, forces, start);
    ASSERT_TRUE(r.converged()) << r.message;
    const GroundedSensitivity sensitivity(ball, forces, r.positions, options.support_nodes, contact);
    ASSERT_TRUE(sensitivity.nonsingular());
    // Sticking holds the feet where the start has them: the differences start from the same one.
    SolveOptions warm;
    warm.start = contact == GroundContact::kSticking ? start.start : r.positions;
    for (int edge = 0; edge < 3; ++edge) {
      const EdgeDistanceFunction phi(0, edge);
      const Eigen::VectorXd gradient = sensitivity.Gradient(phi);
      const double h = 1e-3;
      Eigen::VectorXd fd(24);
      for (int c = 0; c < 24; ++c) {
        Eigen::VectorXd plus = forces, minus = forces;
        plus[c] += h;
        minus[c] -= h;
        const EquilibriumResult rp = solver.Solve(ball, plus, warm);
        const EquilibriumResult rm = solver.Solve(ball, minus, warm);
        ASSERT_TRUE(rp.converged() && rm.converged());
        fd[c] = (phi.Evaluate(ball, rp.positions, nullptr) - phi.Evaluate(ball, rm.positions, nullptr)) / (2 * h);
      }
      EXPECT_LT((gradient - fd).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, fd.cwiseAbs().maxCoeff()) + 1e-8)
          << ToString(contact) << " edge " << edge << "\nadjoint " << gradient.transpose() << "\nfd " << fd.transpose();
    }
  }
}

// The stability (computed on first use) is the grounded solver's own verdict on the same
// null-space Hessian, the same when first asked from two threads at once, and asking for it
// changes no gradient or tangent bit.
TEST(GroundedSensitivity, StabilityOnFirstUseIsTheSolversAndLeavesTheDerivativesUnchanged) {
  const Structure ball = Ball(0.3);
  const GroundedStaticsOptions options = OnFace(ball, 0, 1e-11);
  const GroundedNewtonSolver solver(options);
  SolveOptions start;
  start.start = ExpandedOctahedron(ball);
  const Eigen::VectorXd forces = SomeForces(4);
  const EquilibriumResult r = solver.Solve(ball, forces, start);
  ASSERT_TRUE(r.converged()) << r.message;
  ASSERT_EQ(r.stability, Stability::kStable);
  const GroundedSensitivity asked(ball, forces, r.positions, options.support_nodes,
                                  GroundContact::kSliding);
  const GroundedSensitivity unasked(ball, forces, r.positions, options.support_nodes,
                                    GroundContact::kSliding);
  Stability first = Stability::kNotComputed, second = Stability::kNotComputed;
  std::thread other([&] { second = asked.stability(); });
  first = asked.stability();
  other.join();
  EXPECT_EQ(first, r.stability);
  EXPECT_EQ(second, r.stability);
  const EdgeDistanceFunction phi(0, 1);
  const Eigen::VectorXd a = asked.Gradient(phi), b = unasked.Gradient(phi);
  EXPECT_TRUE(a.allFinite());
  EXPECT_EQ(a, b);
  const Positions ta = asked.PositionDerivative(forces), tb = unasked.PositionDerivative(forces);
  EXPECT_TRUE(ta.allFinite());
  EXPECT_EQ(ta, tb);
}

TEST(GroundedSensitivity, ScoreGradientWithPointMassesMatchesPositionFiniteDifferences) {
  MassModel m;
  m.end_cap_masses.assign(12, 0.0);
  m.end_cap_masses[3] = 0.7;
  m.actuator_masses.assign(24, 0.1);
  const Structure ball = SixStrutBall().WithMassModel(m);
  const Positions x = NewtonSolver().Solve(ball, SomeForces(5)).positions;
  const EdgeDistanceFunction phi(2, 1);
  Positions gradient;
  phi.Evaluate(ball, x, &gradient);
  const double h = 1e-6;
  for (int i = 0; i < 12; ++i) {
    for (int d = 0; d < 3; ++d) {
      Positions plus = x, minus = x;
      plus(d, i) += h;
      minus(d, i) -= h;
      const double fd = (phi.Evaluate(ball, plus, nullptr) - phi.Evaluate(ball, minus, nullptr)) / (2 * h);
      EXPECT_NEAR(gradient(d, i), fd, 1e-8) << i << " " << d;
    }
  }
}

TEST(GroundStatics, BadSupportNodesAreRefusedNamingThem) {
  const Structure ball = Ball(1.0);
  GroundedStaticsOptions options;
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_NE(why.find("not set"), std::string::npos) << why;
  options.support_nodes = {0, 0, 4};
  EXPECT_THROW(GroundedNewtonSolver{options}, std::invalid_argument);
  options.support_nodes = {0, 4, 40};
  try {
    GroundedNewtonSolver(options).Solve(ball, Eigen::VectorXd::Zero(24));
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("node 40 out of range"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ClosedFaceNodes(ball, 8), std::invalid_argument);
  EXPECT_THROW(MakeGroundedSolver("ceres", OnFace(ball, 0)), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity

namespace tensegrity {
namespace {

TEST(Viability, ZeroActuationLandsViableOnTheNextFace) {
  for (double rod_mass : {0.1, 1.0}) {
    const Structure ball = Ball(rod_mass);
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
    const GroundedNewtonSolver solver(OnFace(ball, 0));
    const EquilibriumResult standing = solver.Solve(ball, zero);
    ASSERT_TRUE(standing.converged());
    for (int edge = 0; edge < 3; ++edge) {
      const LandingPrediction landing = PredictLanding(ball, standing.positions, 0, edge);
      EXPECT_GT(landing.min_start_height, 0.0);
      EXPECT_EQ(landing.landing_cables, 2) << "across a closed face's cable lies an open face";
      const ViabilityReport report = CheckViability(ball, zero, landing.landed_positions, landing.landing_nodes);
      EXPECT_TRUE(report.viable) << report.message;
      EXPECT_EQ(report.stability, Stability::kStable);
      EXPECT_TRUE(report.reactions_nonnegative);
      EXPECT_GT(report.com_margin, 0.0);
      EXPECT_GT(report.height_ratio, 0.9);
      EXPECT_NEAR(report.reactions.normal.sum(), report.reactions.weight, 1e-8 * report.reactions.weight);
    }
  }
}

// Forces at f_max on a subset of cables leave the others slack (shorter than their rest length,
// no stiffness): what does the landing statics say? Reported, not assumed.
TEST(Viability, SlackCableShapesAreReportedWithTheirReasons) {
  const Structure ball = Ball(1.0);
  const GroundedNewtonSolver solver(OnFace(ball, 0));
  const Positions octahedron = ExpandedOctahedron(ball);
  int checked = 0;
  for (int subset = 0; subset < 3; ++subset) {
    Eigen::VectorXd forces = Eigen::VectorXd::Zero(24);
    for (int c = subset; c < 24; c += 3) forces[c] = 45.0;  // 8 cables at f_max
    SolveOptions start;
    start.start = octahedron;
    const EquilibriumResult r = solver.Solve(ball, forces, start);
    if (!r.converged()) continue;
    const GroundReactions standing = ComputeGroundReactions(ball, forces, r.positions, solver.options().support_nodes,
                                                            GroundContact::kSliding);
    std::cout << "subset " << subset << " on face 0: CoM height " << standing.com_height
              << " m, lowest other node " << standing.min_node_height << " m"
              << (standing.below_ground ? " (below the ground: it cannot stand on face 0)" : "") << "\n";
    const Evaluation on_face = Evaluate(ball, r.positions, {.support_face = 0});
    const LandingPrediction landing = PredictLanding(ball, r.positions, 0, on_face.edge);
    const ViabilityReport report = CheckViability(ball, forces, landing.landed_positions, landing.landing_nodes);
    int slack = 0;
    for (int c = 0; c < 24; ++c) slack += r.cable_lengths[c] < ball.cable(c).rest_length;
    std::cout << "subset " << subset << ": score on face 0 " << on_face.score << " m, " << slack
              << " slack cables, lands on [" << landing.landing_nodes[0] << ", " << landing.landing_nodes[1]
              << ", " << landing.landing_nodes[2] << "] (" << landing.landing_cables << " cables) after "
              << landing.rotation_angle << " rad; viability: " << report.message << " (height ratio "
              << report.height_ratio << ", CoM margin " << report.com_margin << " m, min normal "
              << report.reactions.min_normal << " N)\n";
    EXPECT_FALSE(report.message.empty());
    if (report.viable) {
      EXPECT_EQ(report.stability, Stability::kStable);
      EXPECT_TRUE(report.reactions_nonnegative);
      EXPECT_GT(report.com_margin, 0.0);
    }
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

}  // namespace
}  // namespace tensegrity
