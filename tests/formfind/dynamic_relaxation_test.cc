#include "formfind/dynamic_relaxation.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "formfind/evaluation.h"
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
// bottom polygon's centre to the top one's, averaged over i; also the spread over i.
std::pair<double, double> PrismTwist(const Positions& x, int n) {
  const Eigen::Vector3d bottom = x.leftCols(n).rowwise().mean();
  const Eigen::Vector3d top = x.rightCols(n).rowwise().mean();
  const Eigen::Vector3d axis = (top - bottom).normalized();
  double sum = 0, lowest = 1e9, highest = -1e9;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d u = x.col(i) - bottom, w = x.col(n + i) - top;
    u -= axis.dot(u) * axis;
    w -= axis.dot(w) * axis;
    const double angle = std::atan2(axis.dot(u.cross(w)), u.dot(w)) * 180.0 / M_PI;
    sum += angle;
    lowest = std::min(lowest, angle);
    highest = std::max(highest, angle);
  }
  return {sum / n, highest - lowest};
}

void ExpectExpandedOctahedron(const Structure& s, const EquilibriumResult& r, double tolerance) {
  ASSERT_TRUE(r.converged()) << r.BriefReport();
  const double edge = std::sqrt(6.0) / 4.0 * kR0;  // NOTES.md: 0.42254 m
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
  const DynamicRelaxation dr({.force_tolerance = 1e-9});
  const EquilibriumResult r = dr.Solve(s, Eigen::VectorXd::Zero(24));
  ExpectExpandedOctahedron(s, r, 1e-9);
  EXPECT_LT(r.max_rod_length_error, 1e-14);
  EXPECT_LT(r.max_rod_length_error_during_run, 1e-14);
  EXPECT_GT(r.energy_peaks, 0);
  EXPECT_LT(r.residual, 1e-9);
}

TEST(DynamicRelaxation, RelaxesIcosahedronToExpandedOctahedronWithBackStep) {
  const Structure s = SixStrutBall();
  const DynamicRelaxation dr({.force_tolerance = 1e-9, .back_step = true});
  const EquilibriumResult r = dr.Solve(s, Eigen::VectorXd::Zero(24));
  ExpectExpandedOctahedron(s, r, 1e-9);
  EXPECT_LT(r.max_rod_length_error_during_run, 1e-14);
}

TEST(DynamicRelaxation, RelaxesIcosahedronToExpandedOctahedronWithThePapersRodForce) {
  const Structure s = SixStrutBall();
  const DynamicRelaxation dr({.force_tolerance = 1e-9, .rod_constraint = RodConstraint::kPaper});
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
      DynamicRelaxation({.force_tolerance = 1e-9}).Solve(s, Eigen::VectorXd::Zero(24));
  ASSERT_TRUE(r.converged()) << r.BriefReport();
  const Evaluation e = Evaluate(s, r.positions);
  // Every closed face is equilateral with side s = √6/4·R0 and the CoM is the centre, so each
  // of the 24 distances is the inradius s/(2√3).
  const double side = std::sqrt(6.0) / 4.0 * kR0;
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
    const EquilibriumResult r = DynamicRelaxation({.force_tolerance = 1e-9}).Solve(s, zero);
    ASSERT_TRUE(r.converged()) << "n = " << n << ": " << r.BriefReport();
    const auto [twist, spread] = PrismTwist(r.positions, n);
    EXPECT_NEAR(twist, 90.0 - 180.0 / n, 1e-7) << "n = " << n;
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
        DynamicRelaxation({.force_tolerance = 1e-9, .rod_constraint = RodConstraint::kPaper})
            .Solve(s, zero);
    ASSERT_TRUE(r.converged()) << "n = " << n << ": " << r.BriefReport();
    // The drifted rods are still identical by symmetry, so the twist is unchanged.
    EXPECT_NEAR(PrismTwist(r.positions, n).first, 90.0 - 180.0 / n, 1e-6) << "n = " << n;
    EXPECT_LT(r.max_rod_length_error_during_run, 0.0014) << "n = " << n;
  }
}

TEST(DynamicRelaxation, BalancesEveryRodUnderRandomForces) {
  const Structure s = SixStrutBall();
  const double tolerance = 1e-4;
  for (bool back_step : {false, true}) {
    const DynamicRelaxation dr({.force_tolerance = tolerance, .back_step = back_step});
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
      {.force_tolerance = tolerance, .rod_constraint = RodConstraint::kPaper});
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
    const EquilibriumResult a = DynamicRelaxation({.force_tolerance = 1e-9}).Solve(s, f);
    const EquilibriumResult b =
        DynamicRelaxation({.force_tolerance = 1e-9, .back_step = true}).Solve(s, f);
    ASSERT_TRUE(a.converged() && b.converged());
    // The same shape (compared through the cable lengths: different paths may leave the
    // structure turned a little, as a falling cat turns with zero angular momentum).
    EXPECT_LT((a.cable_lengths - b.cable_lengths).cwiseAbs().maxCoeff(), 1e-9);
    const EquilibriumResult c =
        DynamicRelaxation({.force_tolerance = 1e-9, .rod_constraint = RodConstraint::kPaper})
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
  EXPECT_NE(message({.force_tolerance = 0}).find("force_tolerance = 0 N"), std::string::npos);
  EXPECT_NE(message({.force_tolerance = INFINITY}).find("force_tolerance"), std::string::npos);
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
  std::vector<EquilibriumResult> serial;
  for (const auto& f : forces) serial.push_back(dr.Solve(s, f));
  std::vector<EquilibriumResult> parallel(forces.size());
  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&, t] {
      for (std::size_t k = t; k < forces.size(); k += 2) parallel[k] = dr.Solve(s, forces[k]);
    });
  }
  for (auto& thread : threads) thread.join();
  for (std::size_t k = 0; k < forces.size(); ++k) {
    EXPECT_EQ(parallel[k].positions, serial[k].positions);
    EXPECT_EQ(parallel[k].iterations, serial[k].iterations);
  }
}

TEST(DynamicRelaxation, RelaxesTheNtrtModels) {
  for (const char* name : {"3Prism", "6BarSphere", "12BarCube", "SuperBall"}) {
    const Structure s = LoadNtrtYaml(
        std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/" + name + ".yaml", {.length_scale = 0.1});
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(s.num_cables());
    for (RodConstraint mode : {RodConstraint::kProjection, RodConstraint::kPaper}) {
      const double tolerance = 1e-6;
      const EquilibriumResult r =
          DynamicRelaxation({.force_tolerance = tolerance, .rod_constraint = mode}).Solve(s, zero);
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

}  // namespace
}  // namespace tensegrity
