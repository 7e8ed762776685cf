#include "formfind/dynamic_relaxation.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "common/solver_threads.h"
#include "formfind/closed_forms.h"
#include "formfind/evaluation.h"
#include "formfind/internal/dr_problem.h"
#include "formfind/internal/dr_relax.h"
#include "formfind/ntrt_yaml.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

constexpr double kR0 = 0.69;  // Table 1

std::vector<Eigen::VectorXd> RandomForces(int count, int num_cables, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 45.0);  // Table 1 actuator range
  std::vector<Eigen::VectorXd> forces;
  for (int k = 0; k < count; ++k) {
    Eigen::VectorXd f(num_cables);
    for (int c = 0; c < num_cables; ++c) f[c] = uniform(rng);
    forces.push_back(f);
  }
  return forces;
}

// Cable forces on every node computed here from eqs. (8)-(10), independently of statics.cc.
Positions IndependentCableForces(const Structure& s, const Positions& x,
                                 const Eigen::VectorXd& actuation) {
  Positions f = Positions::Zero(3, s.num_nodes());
  for (int c = 0; c < s.num_cables(); ++c) {
    const Cable& cable = s.cable(c);
    const Eigen::Vector3d d = x.col(cable.node_b) - x.col(cable.node_a);
    const double length = d.norm();
    const double tension =
        actuation[c] +
        (length > cable.rest_length ? cable.stiffness * (length - cable.rest_length) : 0.0);
    f.col(cable.node_a) += tension * d / length;
    f.col(cable.node_b) -= tension * d / length;
  }
  return f;
}

// A rigid rod held only at its two ends is in equilibrium when the cable forces on its ends have
// zero net force and zero net moment (about the midpoint); the axial component is the rod's
// compression. Returns the worst net force (N) and net moment (N m) over the rods.
std::pair<double, double> WorstRodImbalance(const Structure& s, const Positions& x,
                                            const Eigen::VectorXd& actuation) {
  const Positions f = IndependentCableForces(s, x, actuation);
  double worst_force = 0, worst_moment = 0;
  for (const Rod& rod : s.rods()) {
    const Eigen::Vector3d a = x.col(rod.node_a), b = x.col(rod.node_b);
    const Eigen::Vector3d mid = 0.5 * (a + b);
    const Eigen::Vector3d fa = f.col(rod.node_a), fb = f.col(rod.node_b);
    worst_force = std::max(worst_force, (fa + fb).norm());
    worst_moment = std::max(worst_moment, ((a - mid).cross(fa) + (b - mid).cross(fb)).norm());
  }
  return {worst_force, worst_moment};
}

// Signed twist (degrees) of top node t_i relative to bottom node b_i about the axis from the
// bottom polygon's centre to the top one's, averaged over i; also the spread over i
// (formfind/closed_forms.h, PrismTwistAngles).
std::pair<double, double> PrismTwist(const Positions& x, int n) {
  const std::vector<double> angles = PrismTwistAngles(x, n);
  const auto [lowest, highest] = std::minmax_element(angles.begin(), angles.end());
  return {std::accumulate(angles.begin(), angles.end(), 0.0) / n, *highest - *lowest};
}

void ExpectExpandedOctahedron(const Structure& s, const EquilibriumResult& r, double tolerance) {
  ASSERT_TRUE(r.converged()) << r.BriefReport();
  const double edge = ExpandedOctahedronCableLength(kR0);
  EXPECT_NEAR(edge, 0.42254, 5e-6);
  for (int c = 0; c < s.num_cables(); ++c) {
    EXPECT_NEAR(r.cable_lengths[c], edge, tolerance) << s.CableLabel(c);
  }
  // Rods 2k and 2k+1 are the parallel pairs (structure.cc).
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(RodAxisDistance(s, r.positions, 2 * k, 2 * k + 1), kR0 / 2, tolerance)
        << "rods " << 2 * k << " and " << 2 * k + 1;
    const Eigen::Vector3d u = r.positions.col(4 * k + 1) - r.positions.col(4 * k);
    const Eigen::Vector3d w = r.positions.col(4 * k + 3) - r.positions.col(4 * k + 2);
    EXPECT_NEAR(std::abs(u.normalized().dot(w.normalized())), 1.0, tolerance) << "parallel";
  }
}

TEST(DynamicRelaxation, IsNamedDr) { EXPECT_EQ(DynamicRelaxation().Name(), "dr"); }

TEST(DynamicRelaxation, DefaultsAreTheParametersOfTable1) {
  const DynamicRelaxationOptions o;
  EXPECT_EQ(o.time_step, 0.001);
  EXPECT_EQ(o.nodal_mass, 1.0);
  EXPECT_EQ(o.rod_constraint, RodConstraint::kProjection);
  EXPECT_FALSE(o.back_step);
  std::string why;
  EXPECT_TRUE(o.IsValid(&why)) << why;
}

TEST(DynamicRelaxation, RelaxesIcosahedronToExpandedOctahedronWithProjection) {
  const Structure s = SixStrutBall();
  const DynamicRelaxation dr({.residual_tolerance = 1e-9});
  const EquilibriumResult r = dr.Solve(s, Eigen::VectorXd::Zero(24));
  ExpectExpandedOctahedron(s, r, 1e-9);
  EXPECT_LT(r.max_rod_length_error, 1e-14);
  EXPECT_LT(r.max_rod_length_error_during_run, 1e-14);
  EXPECT_GT(r.energy_peaks, 0);
  EXPECT_LT(r.residual, 1e-9);
}

TEST(DynamicRelaxation, RelaxesIcosahedronToExpandedOctahedronWithBackStep) {
  const Structure s = SixStrutBall();
  const DynamicRelaxation dr({.residual_tolerance = 1e-9, .back_step = true});
  const EquilibriumResult r = dr.Solve(s, Eigen::VectorXd::Zero(24));
  ExpectExpandedOctahedron(s, r, 1e-9);
  EXPECT_LT(r.max_rod_length_error_during_run, 1e-14);
}

TEST(DynamicRelaxation, RelaxesIcosahedronToExpandedOctahedronWithThePapersRodForce) {
  const Structure s = SixStrutBall();
  const DynamicRelaxation dr({.residual_tolerance = 1e-9, .rod_constraint = RodConstraint::kPaper});
  const EquilibriumResult r = dr.Solve(s, Eigen::VectorXd::Zero(24));
  // The rods drift at the acceleration level only; the paper's worst error is 0.14 %.
  EXPECT_LT(r.max_rod_length_error_during_run, 0.0014);
  EXPECT_GE(r.max_rod_length_error_during_run, r.max_rod_length_error);
  // The shape is the expanded octahedron up to that drift.
  ExpectExpandedOctahedron(s, r, 2.0 * r.max_rod_length_error_during_run * kR0 + 1e-9);
}

TEST(DynamicRelaxation, ExpandedOctahedronScoresTheInradiusOfEveryClosedFace) {
  const Structure s = SixStrutBall();
  const EquilibriumResult r =
      DynamicRelaxation({.residual_tolerance = 1e-9}).Solve(s, Eigen::VectorXd::Zero(24));
  ASSERT_TRUE(r.converged()) << r.BriefReport();
  const Evaluation e = Evaluate(s, r.positions);
  // Every closed face is equilateral with side s = √6/4·R0 and the CoM is the centre, so each
  // of the 24 distances is the inradius s/(2√3).
  const double side = ExpandedOctahedronCableLength(kR0);
  const double inradius = side / (2.0 * std::sqrt(3.0));
  EXPECT_NEAR(e.center_of_mass.norm(), 0.0, 1e-12);  // the start is centred; DR keeps it
  ASSERT_EQ(e.distances.size(), 24);
  for (int k = 0; k < 24; ++k) EXPECT_NEAR(e.distances[k], inradius, 1e-9) << "distance " << k;
  EXPECT_NEAR(e.score, inradius, 1e-9);
}

// For the builder's pairing (rod i: b_i–t_{i+1}, vertical cables b_i–t_i, polygons b_i–b_{i+1},
// t_i–t_{i+1}) put b_i at angle 2πi/n and t_i at 2πi/n + α. With equal tension densities q in a
// rod (compression) and a vertical (tension), the axial balance at t_0 holds, and the tangential
// balance there reads q r (sin(α + 2π/n) − sin α) = 0, so α + 2π/n = π − α: α = 90° − 180°/n.
// (The other root, α = −90° − 180°/n, would need compressed polygon cables.) Each rod then spans
// α + 360°/n = 90° + 180°/n.
TEST(DynamicRelaxation, TwistsRegularPrismsByNinetyMinus180OverNDegrees) {
  for (int n = 3; n <= 6; ++n) {
    const Structure s = RegularPrism({.num_struts = n});
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.num_cables());
    const EquilibriumResult r = DynamicRelaxation({.residual_tolerance = 1e-9}).Solve(s, zero);
    ASSERT_TRUE(r.converged()) << "n = " << n << ": " << r.BriefReport();
    const auto [twist, spread] = PrismTwist(r.positions, n);
    EXPECT_NEAR(twist, RegularPrismTwistDegrees(n), 1e-7) << "n = " << n;
    EXPECT_LT(spread, 1e-7) << "n = " << n;
    EXPECT_LT(r.max_rod_length_error, 1e-14);
    // Every cable is taut, so the twist comes from the prestress, not from slack.
    for (int c = 0; c < s.num_cables(); ++c) {
      EXPECT_GT(r.cable_lengths[c], s.cable(c).rest_length) << s.CableLabel(c);
    }
  }
}

TEST(DynamicRelaxation, TwistsRegularPrismsTheSameWithThePapersRodForce) {
  for (int n = 3; n <= 6; ++n) {
    const Structure s = RegularPrism({.num_struts = n});
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.num_cables());
    const EquilibriumResult r =
        DynamicRelaxation({.residual_tolerance = 1e-9, .rod_constraint = RodConstraint::kPaper})
            .Solve(s, zero);
    ASSERT_TRUE(r.converged()) << "n = " << n << ": " << r.BriefReport();
    // The drifted rods are still identical by symmetry, so the twist is unchanged.
    EXPECT_NEAR(PrismTwist(r.positions, n).first, RegularPrismTwistDegrees(n), 1e-6) << "n = " << n;
    EXPECT_LT(r.max_rod_length_error_during_run, 0.0014) << "n = " << n;
  }
}

TEST(DynamicRelaxation, BalancesEveryRodUnderRandomForces) {
  const Structure s = SixStrutBall();
  const double tolerance = 1e-4;
  for (bool back_step : {false, true}) {
    const DynamicRelaxation dr({.residual_tolerance = tolerance, .back_step = back_step});
    for (const Eigen::VectorXd& f : RandomForces(20, 24, 2024)) {
      const EquilibriumResult r = dr.Solve(s, f);
      ASSERT_TRUE(r.converged()) << r.BriefReport();
      EXPECT_LT(r.residual, tolerance);
      EXPECT_LT(r.max_rod_length_error_during_run, 1e-14);
      EXPECT_LT(MaxRodLengthError(s, r.positions), 1e-14);
      // Each end's residual is below the tolerance and the rod's reaction cancels in the sum,
      // so the net force is below 2·tolerance and the net moment below R0·tolerance.
      const auto [force, moment] = WorstRodImbalance(s, r.positions, f);
      EXPECT_LT(force, 2 * tolerance);
      EXPECT_LT(moment, kR0 * tolerance);
      EXPECT_GT(r.rod_compressions.minCoeff(), 0.0) << "rods are compressed";
    }
  }
}

TEST(DynamicRelaxation, BalancesEveryRodUnderRandomForcesWithThePapersRodForce) {
  const Structure s = SixStrutBall();
  const double tolerance = 1e-4;
  const DynamicRelaxation dr(
      {.residual_tolerance = tolerance, .rod_constraint = RodConstraint::kPaper});
  for (const Eigen::VectorXd& f : RandomForces(20, 24, 2024)) {
    const EquilibriumResult r = dr.Solve(s, f);
    ASSERT_TRUE(r.converged()) << r.BriefReport();
    EXPECT_LT(r.max_rod_length_error_during_run, 0.0014);
    const auto [force, moment] = WorstRodImbalance(s, r.positions, f);
    EXPECT_LT(force, 2 * tolerance);
    EXPECT_LT(moment, kR0 * tolerance);
  }
}

TEST(DynamicRelaxation, BothRodConstraintsAndBackStepFindTheSameEquilibrium) {
  const Structure s = SixStrutBall();
  for (const Eigen::VectorXd& f : RandomForces(5, 24, 7)) {
    const EquilibriumResult a = DynamicRelaxation({.residual_tolerance = 1e-9}).Solve(s, f);
    const EquilibriumResult b =
        DynamicRelaxation({.residual_tolerance = 1e-9, .back_step = true}).Solve(s, f);
    ASSERT_TRUE(a.converged() && b.converged());
    // The same shape (compared through the cable lengths: different paths may leave the
    // structure turned a little, as a falling cat turns with zero angular momentum).
    EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-9);
    const EquilibriumResult c =
        DynamicRelaxation({.residual_tolerance = 1e-9, .rod_constraint = RodConstraint::kPaper})
            .Solve(s, f);
    ASSERT_TRUE(c.converged());
    // The paper's rods drift a little, which changes the shape by about as much.
    EXPECT_LT((a.cable_lengths - c.cable_lengths).cwiseAbs().maxCoeff(),
              2.0 * c.max_rod_length_error_during_run * kR0 + 1e-9);
  }
}

TEST(DynamicRelaxation, ReportsTheIterationCapWithoutConverging) {
  const Structure s = SixStrutBall();
  const EquilibriumResult r =
      DynamicRelaxation({.max_iterations = 10}).Solve(s, Eigen::VectorXd::Zero(24));
  EXPECT_EQ(r.termination, EquilibriumTermination::kMaxIterations);
  EXPECT_FALSE(r.converged());
  EXPECT_EQ(r.iterations, 10);
  EXPECT_GT(r.residual, 1e-4);
  EXPECT_NE(r.message.find("iteration cap 10"), std::string::npos) << r.message;
  EXPECT_TRUE(r.positions.allFinite());
}

TEST(DynamicRelaxation, ReportsDivergenceForATimeStepFarTooLarge) {
  const Structure s = SixStrutBall();
  const EquilibriumResult r =
      DynamicRelaxation({.time_step = 1.0}).Solve(s, Eigen::VectorXd::Constant(24, 10.0));
  EXPECT_EQ(r.termination, EquilibriumTermination::kDiverged);
  EXPECT_NE(r.message.find("time_step"), std::string::npos) << r.message;
  EXPECT_EQ(r.positions, s.initial_positions());
}

TEST(DynamicRelaxation, StopsAtOnceWhenStartedAtAnEquilibrium) {
  const Structure s = SixStrutBall();
  const Eigen::VectorXd f = RandomForces(1, 24, 3)[0];
  const DynamicRelaxation dr;
  const EquilibriumResult first = dr.Solve(s, f);
  ASSERT_TRUE(first.converged());
  const EquilibriumResult again = dr.Solve(s, f, {.start = first.positions});
  EXPECT_TRUE(again.converged());
  EXPECT_EQ(again.iterations, 0);
  EXPECT_EQ(again.energy_peaks, 0);
}

TEST(DynamicRelaxation, RefusesInvalidOptionsNamingTheField) {
  auto message = [](const DynamicRelaxationOptions& o) -> std::string {
    try {
      DynamicRelaxation dr(o);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "no exception";
  };
  EXPECT_NE(message({.time_step = -1}).find("time_step = -1 s; must be finite and > 0"),
            std::string::npos);
  EXPECT_NE(message({.time_step = std::nan("")}).find("time_step"), std::string::npos);
  EXPECT_NE(message({.nodal_mass = 0}).find("nodal_mass = 0 kg"), std::string::npos);
  EXPECT_NE(message({.residual_tolerance = 0}).find("residual_tolerance = 0 N"), std::string::npos);
  EXPECT_NE(message({.residual_tolerance = INFINITY}).find("residual_tolerance"),
            std::string::npos);
  EXPECT_NE(message({.max_iterations = 0}).find("max_iterations = 0; must be >= 1"),
            std::string::npos);
  EXPECT_NE(message({.rod_constraint = static_cast<RodConstraint>(7)}).find("rod_constraint"),
            std::string::npos);
  std::string why;
  EXPECT_FALSE(DynamicRelaxationOptions{.nodal_mass = -2}.IsValid(&why));
  EXPECT_EQ(why, "nodal_mass = -2 kg; must be finite and > 0");
  EXPECT_FALSE(DynamicRelaxationOptions{.nodal_mass = -2}.IsValid(nullptr));
}

TEST(DynamicRelaxation, RefusesActuationOfTheWrongSize) {
  EXPECT_THROW(DynamicRelaxation().Solve(SixStrutBall(), Eigen::VectorXd::Zero(23)),
               std::invalid_argument);
}

TEST(RodConstraint, ConvertsToAndFromItsName) {
  for (RodConstraint r : {RodConstraint::kProjection, RodConstraint::kPaper}) {
    EXPECT_EQ(RodConstraintFromString(ToString(r)), r);
  }
  EXPECT_STREQ(ToString(RodConstraint::kProjection), "projection");
  EXPECT_STREQ(ToString(RodConstraint::kPaper), "paper");
  try {
    RodConstraintFromString("shake");
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'shake'"), std::string::npos) << e.what();
  }
}

TEST(DynamicRelaxation, RecordsTheTraceOfFigure2WhenAsked) {
  const Structure s = SixStrutBall();
  const Eigen::VectorXd f = RandomForces(1, 24, 11)[0];
  for (RodConstraint mode : {RodConstraint::kProjection, RodConstraint::kPaper}) {
    for (bool back_step : {false, true}) {
      const DynamicRelaxation dr({.back_step = back_step, .rod_constraint = mode});
      const EquilibriumResult without = dr.Solve(s, f);
      EXPECT_FALSE(without.trace.has_value());
      const EquilibriumResult r = dr.Solve(s, f, {.record_trace = true});
      ASSERT_TRUE(r.converged()) << r.BriefReport();
      // Recording changes nothing else.
      EXPECT_EQ(r.iterations, without.iterations);
      EXPECT_EQ(r.positions, without.positions);
      ASSERT_TRUE(r.trace.has_value());
      const EquilibriumTrace& t = *r.trace;
      ASSERT_EQ(static_cast<int>(t.kinetic_energy.size()), r.iterations);
      ASSERT_EQ(static_cast<int>(t.force_sum.size()), r.iterations);
      ASSERT_EQ(static_cast<int>(t.peaks.size()), r.energy_peaks);
      ASSERT_GT(r.energy_peaks, 2);
      EXPECT_TRUE(std::is_sorted(t.peaks.begin(), t.peaks.end()));
      for (int peak : t.peaks) {
        ASSERT_GE(peak, 1);
        ASSERT_LT(peak, r.iterations);
        EXPECT_EQ(t.kinetic_energy[peak], 0.0) << "velocities are zeroed at a peak";
        // The energy rose up to the peak: the step before it had more than the one before that.
        if (peak >= 2 && t.kinetic_energy[peak - 2] > 0) {
          EXPECT_GE(t.kinetic_energy[peak - 1], t.kinetic_energy[peak - 2]);
        }
      }
      const double ke_max = *std::max_element(t.kinetic_energy.begin(), t.kinetic_energy.end());
      EXPECT_GT(ke_max, 0.1);  // the start is far from equilibrium
      EXPECT_LT(t.kinetic_energy.back(), 1e-8 * ke_max);
      EXPECT_LT(t.force_sum.back(), 1e-3 * t.force_sum.front());
      EXPECT_LT(t.force_sum.back(), 12 * 1e-3);
    }
  }
}

TEST(DynamicRelaxation, StartsWithTheHalfStepOfEquation5) {
  const Structure s = SixStrutBall();
  const Eigen::VectorXd f = RandomForces(1, 24, 13)[0];
  const DynamicRelaxationOptions options{.time_step = 0.002, .nodal_mass = 3.0};
  const double dt = options.time_step, m = options.nodal_mass;
  // From rest, v(Δt/2) = Δt/(2m) F(0), so KE = Δt²/(8m) Σ|F_i(0)|², F(0) the residual forces
  // (the rods' reactions balance the axial part; no velocity, no centripetal term).
  const Positions& x0 = s.initial_positions();
  const double expected =
      dt * dt / (8 * m) * ResidualForces(s, x0, CableForces(s, x0, f)).squaredNorm();
  for (RodConstraint mode : {RodConstraint::kProjection, RodConstraint::kPaper}) {
    DynamicRelaxationOptions o = options;
    o.rod_constraint = mode;
    const EquilibriumResult r = DynamicRelaxation(o).Solve(s, f, {.record_trace = true});
    ASSERT_FALSE(r.trace->kinetic_energy.empty());
    EXPECT_NEAR(r.trace->kinetic_energy[0], expected, 1e-6 * expected) << ToString(mode);
  }
}

TEST(DynamicRelaxation, BackStepRestartsFromLowerPotentialEnergyThanTheLatestConfiguration) {
  // At a kinetic-energy peak the potential energy is at its minimum along the path, so the
  // back-stepped restart lies below the latest configuration, which is already past the peak.
  const Structure s = SixStrutBall();
  for (const Eigen::VectorXd& f : RandomForces(5, 24, 17)) {
    const EquilibriumResult traced = DynamicRelaxation().Solve(s, f, {.record_trace = true});
    ASSERT_FALSE(traced.trace->peaks.empty());
    // Stop right after the first peak: the positions are the restart configuration.
    const int stop = traced.trace->peaks.front() + 1;
    const EquilibriumResult latest = DynamicRelaxation({.max_iterations = stop}).Solve(s, f);
    const EquilibriumResult back =
        DynamicRelaxation({.max_iterations = stop, .back_step = true}).Solve(s, f);
    ASSERT_EQ(latest.energy_peaks, 1);
    ASSERT_EQ(back.energy_peaks, 1);
    EXPECT_LT(PotentialEnergy(s, back.positions, f), PotentialEnergy(s, latest.positions, f));
    EXPECT_LT(back.max_rod_length_error, 1e-14);
  }
}

TEST(DynamicRelaxation, GivesIdenticalResultsFromSeveralThreads) {
  const Structure s = SixStrutBall();
  const std::vector<Eigen::VectorXd> forces = RandomForces(8, 24, 5);
  const DynamicRelaxation dr;
  testing::ExpectSameResultsWhenSharedBetweenThreads(dr, s, forces, 2);
}

TEST(DynamicRelaxation, RelaxesTheNtrtModels) {
  for (const char* name : {"3Prism", "6BarSphere", "12BarCube", "SuperBall"}) {
    const Structure s = LoadNtrtYaml(
        std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/" + name + ".yaml", {.length_scale = 0.1});
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.num_cables());
    for (RodConstraint mode : {RodConstraint::kProjection, RodConstraint::kPaper}) {
      const double tolerance = 1e-6;
      const EquilibriumResult r =
          DynamicRelaxation({.residual_tolerance = tolerance, .rod_constraint = mode})
              .Solve(s, zero);
      ASSERT_TRUE(r.converged()) << name << ": " << r.BriefReport();
      const auto [force, moment] = WorstRodImbalance(s, r.positions, zero);
      EXPECT_LT(force, 2 * tolerance) << name;
      double longest = 0;
      for (const Rod& rod : s.rods()) longest = std::max(longest, rod.length);
      EXPECT_LT(moment, longest * tolerance) << name;
      if (mode == RodConstraint::kProjection) {
        EXPECT_LT(r.max_rod_length_error_during_run, 1e-14) << name;
      } else {
        EXPECT_LT(r.max_rod_length_error_during_run, 0.0014) << name;
      }
    }
  }
}


// ---- Fictitious masses from the stiffness (MassScheme) ---------------------------------------

// The options of the stiffness-based masses as recommended: Barnes' masses with his back-step.
DynamicRelaxationOptions Stiffness(double tolerance = 1e-4) {
  return {.residual_tolerance = tolerance,
          .back_step = true,
          .mass_scheme = MassScheme::kStiffness};
}

// The six-strut ball with its cables' stiffness replaced by `stiffness(c)`.
template <typename F>
Structure BallWithStiffness(F stiffness) {
  const Structure ball = SixStrutBall();
  std::vector<Cable> cables = ball.cables();
  for (int c = 0; c < ball.num_cables(); ++c) cables[c].stiffness = stiffness(c);
  return Structure(ball.node_names(), ball.initial_positions(), ball.rods(), cables);
}

// m_i = λ (Δt²/2) S_i computed here from statics.h, independently of the solver's inner loop:
// S_i = Σ_c (k_c + T_c/l_c) over node i's cables plus |C|/R0 of its rod.
Eigen::VectorXd IndependentStiffnessMasses(const Structure& s, const Positions& x,
                                           const Eigen::VectorXd& f,
                                           const DynamicRelaxationOptions& o) {
  const Eigen::VectorXd lengths = CableLengths(s, x), tensions = CableTensions(s, x, f);
  const Eigen::VectorXd compressions = RodCompressions(s, x, CableForces(s, x, f));
  Eigen::VectorXd stiffness = Eigen::VectorXd::Zero(s.num_nodes());
  for (int c = 0; c < s.num_cables(); ++c) {
    const double k = s.cable(c).stiffness + tensions[c] / lengths[c];
    stiffness[s.cable(c).node_a] += k;
    stiffness[s.cable(c).node_b] += k;
  }
  for (int r = 0; r < s.num_rods(); ++r) {
    stiffness[s.rod(r).node_a] += std::abs(compressions[r]) / s.rod(r).length;
    stiffness[s.rod(r).node_b] += std::abs(compressions[r]) / s.rod(r).length;
  }
  return 0.5 * o.mass_safety_factor * o.time_step * o.time_step * stiffness;
}

// K = −∂F/∂x of the cable forces (statics.h, CableForces), 3n × 3n, by central differences.
Eigen::MatrixXd CableStiffnessByFiniteDifferences(const Structure& s, const Positions& x,
                                                  const Eigen::VectorXd& f) {
  const int n = s.num_nodes();
  const double h = 1e-6;
  Eigen::MatrixXd k(3 * n, 3 * n);
  for (int j = 0; j < 3 * n; ++j) {
    Positions plus = x, minus = x;
    plus(j % 3, j / 3) += h;
    minus(j % 3, j / 3) -= h;
    const Positions df = CableForces(s, plus, f) - CableForces(s, minus, f);
    k.col(j) = -Eigen::Map<const Eigen::VectorXd>(df.data(), 3 * n) / (2 * h);
  }
  return k;
}

TEST(MassScheme, ConvertsToAndFromItsNameAndListsTheValidOnes) {
  for (MassScheme m :
       {MassScheme::kUniform, MassScheme::kStiffness, MassScheme::kAdaptiveTimeStep}) {
    EXPECT_EQ(MassSchemeFromString(ToString(m)), m);
  }
  EXPECT_STREQ(ToString(MassScheme::kUniform), "uniform");
  EXPECT_STREQ(ToString(MassScheme::kStiffness), "stiffness");
  EXPECT_STREQ(ToString(MassScheme::kAdaptiveTimeStep), "adaptive-time-step");
  try {
    MassSchemeFromString("barnes");
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("'barnes'"), std::string::npos) << what;
    EXPECT_NE(what.find("uniform, stiffness or adaptive-time-step"), std::string::npos) << what;
  }
}

TEST(DynamicRelaxation, DefaultsToThePapersUniformMasses) {
  const DynamicRelaxationOptions o;
  EXPECT_EQ(o.mass_scheme, MassScheme::kUniform);
  EXPECT_EQ(o.mass_safety_factor, 1.3);
}

TEST(DynamicRelaxation, RefusesInvalidMassOptionsNamingTheField) {
  std::string why;
  EXPECT_FALSE((DynamicRelaxationOptions{.mass_scheme = MassScheme::kStiffness,
                                         .mass_safety_factor = 0.9})
                   .IsValid(&why));
  EXPECT_EQ(why, "mass_safety_factor = 0.9; must be finite and >= 1 (1: the leapfrog stability "
                 "bound)");
  EXPECT_FALSE(DynamicRelaxationOptions{.mass_safety_factor = std::nan("")}.IsValid(&why));
  EXPECT_NE(why.find("mass_safety_factor = nan"), std::string::npos) << why;
  EXPECT_FALSE(
      DynamicRelaxationOptions{.mass_scheme = static_cast<MassScheme>(9)}.IsValid(&why));
  EXPECT_NE(why.find("mass_scheme = 9"), std::string::npos) << why;
  // The paper's rod force is refused with the stiffness-based masses, naming the way out.
  for (MassScheme m : {MassScheme::kStiffness, MassScheme::kAdaptiveTimeStep}) {
    EXPECT_FALSE((DynamicRelaxationOptions{.rod_constraint = RodConstraint::kPaper,
                                           .mass_scheme = m})
                     .IsValid(&why));
    EXPECT_NE(why.find("need rod_constraint = projection"), std::string::npos) << why;
    EXPECT_THROW(DynamicRelaxation({.rod_constraint = RodConstraint::kPaper, .mass_scheme = m}),
                 std::invalid_argument);
  }
  EXPECT_TRUE((DynamicRelaxationOptions{.rod_constraint = RodConstraint::kPaper}).IsValid(&why));
}

TEST(FictitiousNodalMasses, AreHalfTheSafetyFactorTimesDtSquaredTimesTheNodalStiffness) {
  const Structure s = SixStrutBall();
  const Eigen::VectorXd f = RandomForces(1, 24, 31)[0];
  // At the start and at an equilibrium; Δt = 0.004 s, λ = 1.7 (the masses scale with both).
  const EquilibriumResult eq = DynamicRelaxation().Solve(s, f);
  ASSERT_TRUE(eq.converged());
  const DynamicRelaxationOptions o{.time_step = 0.004, .mass_scheme = MassScheme::kStiffness,
                                   .mass_safety_factor = 1.7};
  for (const Positions& x : {s.initial_positions(), eq.positions}) {
    const Eigen::VectorXd expected = IndependentStiffnessMasses(s, x, f, o);
    const Eigen::VectorXd m = FictitiousNodalMasses(s, x, f, o);
    ASSERT_EQ(m.size(), 12);
    EXPECT_LT((m - expected).cwiseAbs().maxCoeff(), 1e-12 * expected.maxCoeff());
    // The adaptive time step: every node the largest.
    DynamicRelaxationOptions a = o;
    a.mass_scheme = MassScheme::kAdaptiveTimeStep;
    const Eigen::VectorXd equal = FictitiousNodalMasses(s, x, f, a);
    EXPECT_EQ(equal.minCoeff(), equal.maxCoeff());
    EXPECT_NEAR(equal.maxCoeff(), expected.maxCoeff(), 1e-12 * expected.maxCoeff());
  }
  EXPECT_EQ(FictitiousNodalMasses(s, s.initial_positions(), f, {.nodal_mass = 2.5}),
            Eigen::VectorXd::Constant(12, 2.5));
  EXPECT_THROW(FictitiousNodalMasses(s, s.initial_positions(), Eigen::VectorXd::Zero(23), o),
               std::invalid_argument);
  EXPECT_THROW(FictitiousNodalMasses(s, Positions::Zero(3, 11), f, o), std::invalid_argument);
  EXPECT_THROW(FictitiousNodalMasses(s, s.initial_positions(), f, {.mass_safety_factor = 0.5}),
               std::invalid_argument);
}

// The stability bound of MassScheme::kStiffness: with λ = 1, Δt² λ_max(M⁻¹K) < 4 for the cables'
// stiffness K taken by finite differences, on structures of uniform and of very mixed stiffness.
// The bound is not loose by much: the stiffest mode reaches more than a third of it.
TEST(FictitiousNodalMasses, KeepLeapfrogStableByTheGershgorinBound) {
  const std::vector<Structure> structures = {
      SixStrutBall(), RegularPrism({.num_struts = 5}),
      BallWithStiffness([](int c) { return c % 3 == 0 ? 4500.0 : (c % 3 == 1 ? 450.0 : 45.0); })};
  for (const Structure& s : structures) {
    for (const Eigen::VectorXd& f : RandomForces(3, s.num_cables(), 41)) {
      const EquilibriumResult eq = DynamicRelaxation().Solve(s, f);
      for (const Positions& x : {s.initial_positions(), eq.positions}) {
        const DynamicRelaxationOptions o{.time_step = 0.01,
                                         .mass_scheme = MassScheme::kStiffness,
                                         .mass_safety_factor = 1.0};
        const Eigen::VectorXd m = FictitiousNodalMasses(s, x, f, o);
        // M^(−1/2) K M^(−1/2) is symmetric with the eigenvalues of M⁻¹K.
        Eigen::VectorXd scale(3 * s.num_nodes());
        for (int i = 0; i < 3 * s.num_nodes(); ++i) scale[i] = 1.0 / std::sqrt(m[i / 3]);
        const Eigen::MatrixXd k = CableStiffnessByFiniteDifferences(s, x, f);
        const Eigen::MatrixXd scaled = scale.asDiagonal() * (0.5 * (k + k.transpose())) *
                                       scale.asDiagonal();
        const double lambda_max =
            Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(scaled).eigenvalues().maxCoeff();
        const double dt2 = o.time_step * o.time_step;
        EXPECT_LT(dt2 * lambda_max, 4.0);
        EXPECT_GT(dt2 * lambda_max, 4.0 / 3.0);
      }
    }
  }
}

// A rod hanging on one cable without stiffness or actuation: no force and no stiffness at its two
// nodes. They get the floor (1e-6 × the largest mass), not 0 (which would give an infinite kick,
// 0 · ∞ = NaN, and a diverged run), and the prism beside it relaxes to its closed-form twist.
TEST(DynamicRelaxation, FloorsTheMassOfANodeWithoutStiffnessAndStillConverges) {
  const int n = 4;
  const Structure prism = RegularPrism({.num_struts = n});
  Positions x(3, 2 * n + 2);
  x << prism.initial_positions(), Eigen::Vector3d(2, 0, 0), Eigen::Vector3d(2, 0, 1);
  std::vector<Rod> rods = prism.rods();
  rods.push_back({.node_a = 2 * n, .node_b = 2 * n + 1, .length = 1.0});
  std::vector<Cable> cables = prism.cables();
  cables.push_back({.node_a = 0, .node_b = 2 * n, .rest_length = 1.0, .stiffness = 0.0});
  const Structure s({}, x, rods, cables);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.num_cables());
  for (MassScheme scheme : {MassScheme::kStiffness, MassScheme::kAdaptiveTimeStep}) {
    DynamicRelaxationOptions o = Stiffness(1e-9);
    o.mass_scheme = scheme;
    const Eigen::VectorXd m = FictitiousNodalMasses(s, x, zero, o);
    ASSERT_TRUE(m.allFinite());
    EXPECT_GT(m.minCoeff(), 0.0);
    if (scheme == MassScheme::kStiffness) {
      EXPECT_DOUBLE_EQ(m[2 * n], 1e-6 * m.maxCoeff());
      EXPECT_DOUBLE_EQ(m[2 * n + 1], 1e-6 * m.maxCoeff());
    }
    const EquilibriumResult r = DynamicRelaxation(o).Solve(s, zero);
    ASSERT_TRUE(r.converged()) << ToString(scheme) << ": " << r.BriefReport();
    // The free rod never moves (but for the rounding of the projection).
    EXPECT_LT((r.positions.rightCols(2) - x.rightCols(2)).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_NEAR(PrismTwist(r.positions.leftCols(2 * n), n).first, RegularPrismTwistDegrees(n), 1e-7);
  }
  // Every cable without stiffness or actuation: no stiffness anywhere, no force either.
  const Structure limp = BallWithStiffness([](int) { return 0.0; });
  const Eigen::VectorXd m =
      FictitiousNodalMasses(limp, limp.initial_positions(), Eigen::VectorXd::Zero(24), Stiffness());
  EXPECT_EQ(m, Eigen::VectorXd::Constant(12, 1.0)) << "nodal_mass when nothing is stiff";
  const EquilibriumResult r = DynamicRelaxation(Stiffness()).Solve(limp, Eigen::VectorXd::Zero(24));
  EXPECT_TRUE(r.converged());
  EXPECT_EQ(r.iterations, 0);
}

TEST(DynamicRelaxation, StiffnessMassesRelaxIcosahedronToExpandedOctahedron) {
  const Structure s = SixStrutBall();
  for (MassScheme scheme : {MassScheme::kStiffness, MassScheme::kAdaptiveTimeStep}) {
    for (bool back_step : {false, true}) {
      DynamicRelaxationOptions o = Stiffness(1e-9);
      o.mass_scheme = scheme;
      o.back_step = back_step;
      const EquilibriumResult r = DynamicRelaxation(o).Solve(s, Eigen::VectorXd::Zero(24));
      ExpectExpandedOctahedron(s, r, 1e-9);
      EXPECT_LT(r.max_rod_length_error_during_run, 1e-14);
    }
  }
}

TEST(DynamicRelaxation, StiffnessMassesTwistRegularPrismsByNinetyMinus180OverNDegrees) {
  for (int n = 3; n <= 8; ++n) {
    const Structure s = RegularPrism({.num_struts = n});
    const EquilibriumResult r =
        DynamicRelaxation(Stiffness(1e-9)).Solve(s, Eigen::VectorXd::Zero(s.num_cables()));
    ASSERT_TRUE(r.converged()) << "n = " << n << ": " << r.BriefReport();
    const auto [twist, spread] = PrismTwist(r.positions, n);
    EXPECT_NEAR(twist, RegularPrismTwistDegrees(n), 1e-7) << "n = " << n;
    EXPECT_LT(spread, 1e-7) << "n = " << n;
    EXPECT_LT(r.max_rod_length_error_during_run, 1e-14);
  }
}

// The masses change the path, not the stationary point: the same equilibria as the paper's
// uniform masses, compared through the cable lengths (rigid-motion invariant). At 1e-9 N both
// agree to 1e-8 m; at the default 1e-4 N to 1e-5 m (the error is ~3.5e-3 m per N of tolerance).
TEST(DynamicRelaxation, StiffnessMassesFindTheSameEquilibriaAsUniformMasses) {
  const Structure s = SixStrutBall();
  const std::vector<Eigen::VectorXd> forces = RandomForces(10, 24, 2024);
  for (const double tolerance : {1e-9, 1e-4}) {
    const double agreement = tolerance < 1e-6 ? 1e-8 : 1e-5;
    const DynamicRelaxation uniform({.residual_tolerance = tolerance});
    for (MassScheme scheme : {MassScheme::kStiffness, MassScheme::kAdaptiveTimeStep}) {
      for (bool back_step : {false, true}) {
        const DynamicRelaxation dr({.residual_tolerance = tolerance,
                                    .back_step = back_step,
                                    .mass_scheme = scheme});
        for (const Eigen::VectorXd& f : forces) {
          const EquilibriumResult a = uniform.Solve(s, f), b = dr.Solve(s, f);
          ASSERT_TRUE(a.converged() && b.converged()) << b.BriefReport();
          EXPECT_LT(b.residual, tolerance);
          EXPECT_LT(b.max_rod_length_error_during_run, 1e-14);
          EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), agreement)
              << ToString(scheme) << (back_step ? ", back-step" : "");
          const auto [force, moment] = WorstRodImbalance(s, b.positions, f);
          EXPECT_LT(force, 2 * tolerance);
          EXPECT_LT(moment, kR0 * tolerance);
        }
      }
    }
  }
}

TEST(DynamicRelaxation, StiffnessMassesRelaxTheNtrtModels) {
  for (const char* name : {"3Prism", "6BarSphere", "12BarCube", "SuperBall"}) {
    const Structure s = LoadNtrtYaml(
        std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/" + name + ".yaml", {.length_scale = 0.1});
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.num_cables());
    const EquilibriumResult a = DynamicRelaxation({.residual_tolerance = 1e-9}).Solve(s, zero);
    const EquilibriumResult b = DynamicRelaxation(Stiffness(1e-9)).Solve(s, zero);
    ASSERT_TRUE(a.converged() && b.converged()) << name << ": " << b.BriefReport();
    EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-8) << name;
    EXPECT_LT(b.max_rod_length_error_during_run, 1e-14) << name;
  }
}

// Iteration counts are deterministic. On the six-strut ball under random forces in [0, 45] N at
// 1e-4 N, Barnes' masses with the back-step need at least 3× fewer than the paper's settings
// (Δt = 0.001 s, m = 1 kg) for every force vector (measured: ~17×), and without the back-step
// (λ = 2) still at least 3× fewer.
TEST(DynamicRelaxation, StiffnessMassesNeedAtLeastThreeTimesFewerIterationsThanThePaper) {
  const Structure s = SixStrutBall();
  const DynamicRelaxation paper;
  const DynamicRelaxation barnes(Stiffness());
  const DynamicRelaxation plain({.mass_scheme = MassScheme::kStiffness, .mass_safety_factor = 2});
  const DynamicRelaxation adaptive(
      {.back_step = true, .mass_scheme = MassScheme::kAdaptiveTimeStep});
  for (const Eigen::VectorXd& f : RandomForces(30, 24, 99)) {
    const EquilibriumResult reference = paper.Solve(s, f);
    ASSERT_TRUE(reference.converged());
    for (const DynamicRelaxation* dr : {&barnes, &plain, &adaptive}) {
      const EquilibriumResult r = dr->Solve(s, f);
      ASSERT_TRUE(r.converged()) << r.BriefReport();
      EXPECT_LE(3 * r.iterations, reference.iterations) << r.message;
      EXPECT_LT(r.residual, 1e-4);
      EXPECT_EQ(r.message.find("raised"), std::string::npos) << "no safeguard needed here";
    }
  }
}

// A stiff cable slack at the equilibrium (k from 45 to 4500 N/m, zero forces), without back-step
// and with λ near 1: the restarts fall into a cycle through the cable's slack/taut kink in which
// the potential energy rises and falls, and without the safeguard neither scheme below converges
// in 100,000 iterations. The safeguard doubles the masses at the rise and the run converges (in
// ~300 iterations), to the equilibrium of the uniform masses.
TEST(DynamicRelaxation, StiffnessMassesAreRaisedWhenThePotentialEnergyRisesBetweenRestarts) {
  const Structure s =
      BallWithStiffness([](int c) { return c % 3 == 0 ? 4500.0 : (c % 3 == 1 ? 450.0 : 45.0); });
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(24);
  const EquilibriumResult uniform = DynamicRelaxation().Solve(s, zero);
  ASSERT_TRUE(uniform.converged());
  for (const auto& [scheme, safety] : {std::pair{MassScheme::kStiffness, 1.2},
                                       std::pair{MassScheme::kAdaptiveTimeStep, 1.3}}) {
    const EquilibriumResult r = DynamicRelaxation({.max_iterations = 20000,
                                                   .mass_scheme = scheme,
                                                   .mass_safety_factor = safety})
                                    .Solve(s, zero);
    ASSERT_TRUE(r.converged()) << r.BriefReport();
    EXPECT_NE(r.message.find("raised to"), std::string::npos) << r.message;
    EXPECT_LT((r.cable_lengths - uniform.cable_lengths).cwiseAbs().maxCoeff(), 1e-5);
    EXPECT_LT(r.iterations, uniform.iterations);
  }
}

// Where the stiffness differs from node to node (4 cables 44× stiffer than the other 20), masses
// per node beat one adaptive time step for all (measured: about half the iterations).
TEST(DynamicRelaxation, StiffnessMassesPerNodeBeatOneAdaptiveTimeStepOnMixedStiffness) {
  const Structure s = BallWithStiffness([](int c) { return c < 4 ? 20000.0 : 450.0; });
  int per_node = 0, adaptive = 0;
  for (const Eigen::VectorXd& f : RandomForces(10, 24, 5)) {
    const EquilibriumResult a = DynamicRelaxation(Stiffness()).Solve(s, f);
    DynamicRelaxationOptions o = Stiffness();
    o.mass_scheme = MassScheme::kAdaptiveTimeStep;
    const EquilibriumResult b = DynamicRelaxation(o).Solve(s, f);
    ASSERT_TRUE(a.converged() && b.converged());
    EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-5);
    per_node += a.iterations, adaptive += b.iterations;
  }
  EXPECT_LT(per_node, adaptive * 3 / 4);
}

TEST(DynamicRelaxation, StiffnessMassesRecordTheTraceWithoutChangingTheRun) {
  const Structure s = SixStrutBall();
  const Eigen::VectorXd f = RandomForces(1, 24, 11)[0];
  for (bool back_step : {false, true}) {
    DynamicRelaxationOptions o = Stiffness();
    o.back_step = back_step;
    const DynamicRelaxation dr(o);
    const EquilibriumResult without = dr.Solve(s, f);
    const EquilibriumResult r = dr.Solve(s, f, {.record_trace = true});
    ASSERT_TRUE(r.converged()) << r.BriefReport();
    EXPECT_EQ(r.iterations, without.iterations);
    EXPECT_EQ(r.positions, without.positions);
    const EquilibriumTrace& t = *r.trace;
    ASSERT_EQ(static_cast<int>(t.kinetic_energy.size()), r.iterations);
    ASSERT_EQ(static_cast<int>(t.peaks.size()), r.energy_peaks);
    for (int peak : t.peaks) EXPECT_EQ(t.kinetic_energy[peak], 0.0);
    EXPECT_LT(t.force_sum.back(), 1e-3 * t.force_sum.front());
  }
}

// From rest, v(Δt/2) = Δt/(2 m_i) F_i(0) per node, so KE = Σ_i Δt²/(8 m_i) |F_i(0)|² with the
// masses of FictitiousNodalMasses and the residual forces F(0).
TEST(DynamicRelaxation, StiffnessMassesStartWithTheHalfStepOfEquation5) {
  const Structure s = SixStrutBall();
  const Eigen::VectorXd f = RandomForces(1, 24, 13)[0];
  const Positions& x0 = s.initial_positions();
  const Positions residual = ResidualForces(s, x0, CableForces(s, x0, f));
  const DynamicRelaxationOptions o{.time_step = 0.002, .mass_scheme = MassScheme::kStiffness};
  const Eigen::VectorXd m = IndependentStiffnessMasses(s, x0, f, o);
  double expected = 0;
  for (int i = 0; i < 12; ++i) {
    expected += o.time_step * o.time_step / (8 * m[i]) * residual.col(i).squaredNorm();
  }
  const EquilibriumResult r = DynamicRelaxation(o).Solve(s, f, {.record_trace = true});
  ASSERT_FALSE(r.trace->kinetic_energy.empty());
  // The projection then removes the rods' relative axial velocity, which is 0 to first order.
  EXPECT_NEAR(r.trace->kinetic_energy[0], expected, 1e-3 * expected);
}

TEST(DynamicRelaxation, StiffnessMassesStopAtOnceAtAnEquilibriumAndHonourTheTimeLimit) {
  const Structure s = SixStrutBall();
  const Eigen::VectorXd f = RandomForces(1, 24, 3)[0];
  const DynamicRelaxation dr(Stiffness());
  const EquilibriumResult first = dr.Solve(s, f);
  ASSERT_TRUE(first.converged());
  const EquilibriumResult again = dr.Solve(s, f, {.start = first.positions});
  EXPECT_TRUE(again.converged());
  EXPECT_EQ(again.iterations, 0);
  // A tolerance below rounding never converges; the deadline (checked every 64 steps) ends it.
  const EquilibriumResult limited =
      DynamicRelaxation(Stiffness(1e-300)).Solve(s, f, {.time_limit_s = 1e-3});
  EXPECT_EQ(limited.termination, EquilibriumTermination::kTimeLimit) << limited.BriefReport();
  EXPECT_TRUE(limited.positions.allFinite());
}

TEST(DynamicRelaxation, StiffnessMassesGiveIdenticalResultsFromSeveralThreads) {
  const Structure s = SixStrutBall();
  const std::vector<Eigen::VectorXd> forces = RandomForces(8, 24, 5);
  const DynamicRelaxation dr(Stiffness());
  testing::ExpectSameResultsWhenSharedBetweenThreads(dr, s, forces, 2);
}


// ---- Results pinned bit for bit --------------------------------------------------------------

// FNV-1a over 64-bit words (the bit patterns of the doubles), independent of byte order.
struct Fingerprint {
  std::uint64_t hash = 14695981039346656037ull;
  void Word(std::uint64_t word) {
    for (int shift = 0; shift < 64; shift += 8) {
      hash = (hash ^ ((word >> shift) & 0xff)) * 1099511628211ull;
    }
  }
  void Add(double value) {
    std::uint64_t bits;
    std::memcpy(&bits, &value, sizeof bits);
    Word(bits);
  }
};

// Everything dynamic relaxation itself decides: iterations, peaks, termination, the worst rod
// error of the run, every coordinate, and the trace when recorded.
std::uint64_t FingerprintOf(const EquilibriumResult& r) {
  Fingerprint f;
  f.Word(static_cast<std::uint64_t>(r.iterations));
  f.Word(static_cast<std::uint64_t>(r.energy_peaks));
  f.Word(static_cast<std::uint64_t>(r.termination));
  f.Add(r.max_rod_length_error_during_run);
  for (Eigen::Index i = 0; i < r.positions.size(); ++i) f.Add(r.positions.data()[i]);
  if (r.trace) {
    for (double e : r.trace->kinetic_energy) f.Add(e);
    for (double s : r.trace->force_sum) f.Add(s);
    for (int p : r.trace->peaks) f.Word(static_cast<std::uint64_t>(p));
  }
  return f.hash;
}

// Forces in [0, 45) N from mt19937's raw output, which the standard fixes (its distributions it
// does not).
Eigen::VectorXd PinnedForces(int num_cables, unsigned seed) {
  std::mt19937 rng(seed);
  Eigen::VectorXd forces(num_cables);
  for (int c = 0; c < num_cables; ++c) forces[c] = 45.0 * (rng() / 4294967296.0);
  return forces;
}

// The results must be the same bit for bit on every machine (the same seed gives the same
// search). The values are those of the rod-by-rod scalar kernel that the two-rods-per-register
// one replaced, on x86-64 with SSE2: same IEEE operations in the same order, nothing fused. They
// cover both rod constraints, back-step, both mass schemes, the trace, an odd number of rods and
// cables (3-prism: the scalar tail) and uneven node degrees (12-bar cube). A deliberate change
// of the arithmetic (of the solver or of the start's projection, ProjectOntoRodLengths) changes
// them: replace them by the values printed, and say so in the change.
TEST(DynamicRelaxation, ReproducesPinnedResultsBitForBit) {
  const Structure ball = SixStrutBall();
  const Structure prism = RegularPrism({.num_struts = 3});
  const Structure cube = LoadNtrtYaml(std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/12BarCube.yaml",
                                      {.length_scale = 0.1});
  struct Case {
    const char* name;
    const Structure* structure;
    DynamicRelaxationOptions options;
    bool trace;
    unsigned seed;  // 0: no actuation
    int iterations;
    std::uint64_t fingerprint;
  };
  const DynamicRelaxationOptions paper_rod{.rod_constraint = RodConstraint::kPaper};
  const DynamicRelaxationOptions back_step{.back_step = true};
  const DynamicRelaxationOptions stiffness{.back_step = true,
                                           .mass_scheme = MassScheme::kStiffness};
  const DynamicRelaxationOptions adaptive{.mass_scheme = MassScheme::kAdaptiveTimeStep};
  const DynamicRelaxationOptions tight{.residual_tolerance = 1e-6};
  const DynamicRelaxationOptions tight_paper_rod{.residual_tolerance = 1e-6,
                                                 .rod_constraint = RodConstraint::kPaper};
  const DynamicRelaxationOptions tight_stiffness{
      .residual_tolerance = 1e-6, .back_step = true, .mass_scheme = MassScheme::kStiffness};
  const std::vector<Case> cases = {
      {"ball", &ball, {}, false, 1, 977, 0x6e048c0d30621dd1},
      {"ball", &ball, {}, false, 2, 869, 0x109ae57f4c3753a7},
      {"ball, trace", &ball, {}, true, 1, 977, 0x9160f7a759b19096},
      {"ball, trace", &ball, {}, true, 2, 869, 0xc58da2ecdf361c18},
      {"ball, paper's rod force", &ball, paper_rod, false, 1, 977, 0xbbd3f7f4faebc7f7},
      {"ball, paper's rod force", &ball, paper_rod, false, 2, 869, 0xa33dbab9c9328eeb},
      {"ball, back-step", &ball, back_step, false, 1, 947, 0x602d0a83e6e2cfc5},
      {"ball, back-step", &ball, back_step, false, 2, 910, 0x3c4269a5787ca6da},
      {"ball, stiffness masses", &ball, stiffness, false, 1, 50, 0xba6cfce7dd7d2a9e},
      {"ball, stiffness masses", &ball, stiffness, false, 2, 50, 0x32ef98ff9f4e61ac},
      {"ball, adaptive step, trace", &ball, adaptive, true, 1, 89, 0xcc7b25fdcc0a81eb},
      {"ball, adaptive step, trace", &ball, adaptive, true, 2, 89, 0x99933d74c48bb305},
      {"3-prism", &prism, tight, false, 0, 766, 0x6dc42f59025a4470},
      {"3-prism, paper's rod force", &prism, tight_paper_rod, false, 0, 766, 0xc032cc55c2fc4941},
      {"12-bar cube, stiffness masses", &cube, tight_stiffness, false, 0, 66, 0x3553be5795bc1eb7},
  };
  for (const Case& c : cases) {
    const int num_cables = c.structure->num_cables();
    const Eigen::VectorXd forces =
        c.seed == 0 ? Eigen::VectorXd::Zero(num_cables) : PinnedForces(num_cables, c.seed);
    const EquilibriumResult r =
        DynamicRelaxation(c.options).Solve(*c.structure, forces, {.record_trace = c.trace});
    ASSERT_TRUE(r.converged()) << c.name << ", seed " << c.seed << ": " << r.BriefReport();
    EXPECT_EQ(r.iterations, c.iterations) << c.name << ", seed " << c.seed;
    EXPECT_EQ(FingerprintOf(r), c.fingerprint)
        << c.name << ", seed " << c.seed << ": fingerprint 0x" << std::hex << FingerprintOf(r);
  }
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool SameBits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
}

// The kernel's copies for wider instruction sets (AVX2, AVX-512F, where this CPU has them) run
// the same IEEE operations in the same order on more lanes at a time: every result of the
// pinned cases' settings, trace included, must equal the baseline copy's bit for bit.
TEST(DynamicRelaxation, EveryInstructionSetCopyOfTheKernelGivesTheBaselineBits) {
  using dr_internal::KernelIsa;
  const Structure ball = SixStrutBall();
  const Structure prism = RegularPrism({.num_struts = 3});
  const Structure cube = LoadNtrtYaml(std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/12BarCube.yaml",
                                      {.length_scale = 0.1});
  struct Case {
    const Structure* structure;
    DynamicRelaxationOptions options;
    bool trace;
    unsigned seed;  // 0: no actuation
  };
  const std::vector<Case> cases = {
      {&ball, {}, false, 1},
      {&ball, {}, true, 2},
      {&ball, {.rod_constraint = RodConstraint::kPaper}, true, 1},
      {&ball, {.back_step = true}, false, 2},
      {&ball, {.back_step = true, .mass_scheme = MassScheme::kStiffness}, true, 1},
      {&ball, {.mass_scheme = MassScheme::kAdaptiveTimeStep}, true, 2},
      {&ball, {.residual_tolerance = 1e-12, .max_iterations = 300}, true, 3},  // cut short
      {&prism, {.residual_tolerance = 1e-6}, true, 0},
      {&prism, {.residual_tolerance = 1e-6, .rod_constraint = RodConstraint::kPaper}, true, 4},
      {&cube,
       {.residual_tolerance = 1e-6, .back_step = true, .mass_scheme = MassScheme::kStiffness},
       true,
       0},
  };
  int compared = 0;
  for (const Case& c : cases) {
    const int num_cables = c.structure->num_cables();
    const Eigen::VectorXd forces =
        c.seed == 0 ? Eigen::VectorXd::Zero(num_cables) : PinnedForces(num_cables, c.seed);
    Positions start = c.structure->initial_positions();
    ProjectOntoRodLengths(*c.structure, &start);
    const dr_internal::Problem problem = dr_internal::Flatten(*c.structure, forces);
    const SolveControl control{.record_trace = c.trace};
    auto run = [&](KernelIsa isa, EquilibriumTrace* trace, Positions* positions) {
      return dr_internal::RelaxProblem(problem, c.options, start, control, trace, positions, isa);
    };
    EquilibriumTrace baseline_trace;
    Positions baseline_positions;
    const dr_internal::Outcome baseline =
        run(KernelIsa::kBaseline, &baseline_trace, &baseline_positions);
    for (KernelIsa isa : {KernelIsa::kAvx2, KernelIsa::kAvx512}) {
      if (!dr_internal::KernelIsaAvailable(isa)) continue;
      EquilibriumTrace trace;
      Positions positions;
      const dr_internal::Outcome out = run(isa, &trace, &positions);
      const std::string what = std::string(ToString(isa)) + ", case " +
                               std::to_string(&c - cases.data());
      EXPECT_EQ(out.termination, baseline.termination) << what;
      EXPECT_EQ(out.iterations, baseline.iterations) << what;
      EXPECT_EQ(out.energy_peaks, baseline.energy_peaks) << what;
      EXPECT_EQ(out.mass_raises, baseline.mass_raises) << what;
      EXPECT_TRUE(SameBits(out.residual, baseline.residual)) << what;
      EXPECT_TRUE(SameBits(out.max_rod_error, baseline.max_rod_error)) << what;
      ASSERT_EQ(positions.size(), baseline_positions.size()) << what;
      EXPECT_EQ(std::memcmp(positions.data(), baseline_positions.data(),
                            sizeof(double) * positions.size()),
                0)
          << what;
      EXPECT_TRUE(SameBits(trace.kinetic_energy, baseline_trace.kinetic_energy)) << what;
      EXPECT_TRUE(SameBits(trace.force_sum, baseline_trace.force_sum)) << what;
      EXPECT_TRUE(trace.peaks == baseline_trace.peaks) << what;
      ++compared;
    }
  }
  if (compared == 0) GTEST_SKIP() << "this CPU runs the baseline copy only";
}

}  // namespace
}  // namespace tensegrity
