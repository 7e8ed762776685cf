// Cross-check of the independent equilibrium solvers on the same inputs (STYLE.md: IPC Toolkit's
// brute-force comparison): dynamic relaxation (explicit dynamics with kinetic damping), Newton on
// the rod manifold (exact Hessian) and Ceres (L-BFGS on the energy + Levenberg–Marquardt with
// automatic derivatives) must land on the same equilibrium of the six-strut ball.
#include <cmath>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "formfind/ntrt_yaml.h"
#include "formfind/statics.h"
#include "optim/equilibrium_solvers.h"

namespace tensegrity {
namespace {

TEST(AlignedMaxDistance, IsZeroForARigidMotionAndNotForAMirrorImage) {
  const Positions x = SixStrutBall().initial_positions();
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Positions moved = (rotation * x).colwise() + Eigen::Vector3d(0.3, -1, 2);
  EXPECT_LT(AlignedMaxDistance(x, moved), 1e-12);
  Positions mirrored = x;
  mirrored.row(0) = -mirrored.row(0);
  mirrored.col(0) += Eigen::Vector3d(0.05, 0, 0);  // break the ball's own mirror symmetry
  EXPECT_GT(AlignedMaxDistance(x, mirrored), 1e-3);
}

// Agreement: positions within 1e-6 m after alignment and scores within 1e-7 m. Different
// equilibria: both converged, positions more than 1e-3 m apart; these are counted and reported,
// and may be at most kMaxDifferent of the 50 cases (4 %): the solvers follow different paths
// (dynamics vs descent), so a start near a basin boundary may legitimately split. Anything in
// between is a failure (the same equilibrium, solved inaccurately).
constexpr int kCases = 50;
constexpr int kMaxDifferent = 2;

TEST(SolverAgreement, DrNewtonAndCeresFindTheSameEquilibriaOnFiftyRandomForceVectors) {
  const Structure ball = SixStrutBall();
  EquilibriumSolverOptions options;
  options.dr.residual_tolerance = 1e-9;  // tight: DR's default is 1e-4 N
  options.newton.residual_tolerance = 1e-9;
  options.ceres.residual_tolerance = 1e-9;
  std::vector<std::string> names = {"dr", "newton"};
#ifdef TENSEGRITY_WITH_CERES
  names.push_back("ceres");
#endif
  std::vector<std::unique_ptr<EquilibriumSolver>> solvers;
  for (const auto& name : names) solvers.push_back(MakeEquilibriumSolver(name, options));

  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> uniform(0.0, 45.0);
  // Pairs (reference newton = index 1) against dr and ceres.
  std::vector<int> agree(names.size(), 0), different(names.size(), 0);
  std::vector<double> worst_distance(names.size(), 0), worst_score(names.size(), 0);
  for (int trial = 0; trial < kCases; ++trial) {
    Eigen::VectorXd forces(24);
    for (int c = 0; c < 24; ++c) forces[c] = uniform(rng);
    std::vector<EquilibriumResult> results;
    for (const auto& solver : solvers) {
      results.push_back(solver->Solve(ball, forces));
      ASSERT_TRUE(results.back().converged())
          << solver->Name() << ", trial " << trial << ": " << results.back().BriefReport();
      EXPECT_LE(results.back().residual, 1e-9) << solver->Name();
    }
    const EquilibriumResult& reference = results[1];
    const double reference_score = Evaluate(ball, reference.positions).score;
    for (size_t s = 0; s < names.size(); ++s) {
      if (s == 1) continue;
      const double distance = AlignedMaxDistance(reference.positions, results[s].positions);
      const double score_gap =
          std::abs(Evaluate(ball, results[s].positions).score - reference_score);
      if (distance <= 1e-6 && score_gap <= 1e-7) {
        ++agree[s];
        worst_distance[s] = std::max(worst_distance[s], distance);
        worst_score[s] = std::max(worst_score[s], score_gap);
      } else if (distance > 1e-3) {
        ++different[s];
        std::cout << "[ different ] trial " << trial << ": " << names[s]
                  << " and newton found different equilibria (" << distance << " m apart)\n";
      } else {
        ADD_FAILURE() << names[s] << " vs newton, trial " << trial << ": " << distance
                      << " m apart after alignment, scores " << score_gap
                      << " m apart: the same equilibrium solved inaccurately";
      }
    }
  }
  for (size_t s = 0; s < names.size(); ++s) {
    if (s == 1) continue;
    std::cout << "[ agreement ] " << names[s] << " vs newton: " << agree[s] << " of " << kCases
              << " agree (worst " << worst_distance[s] << " m, score " << worst_score[s]
              << " m), " << different[s] << " different equilibria\n";
    RecordProperty(names[s] + "_different_equilibria", different[s]);
    EXPECT_LE(different[s], kMaxDifferent) << names[s];
  }
}

// Barnes' stiffness-based masses (with back-step) and the adaptive time step change DR's path,
// not its stationary points: the same equilibria as Newton's on the same fifty force vectors.
TEST(SolverAgreement, DrWithStiffnessMassesOrAdaptiveStepFindsNewtonsEquilibria) {
  const Structure ball = SixStrutBall();
  const NewtonSolver newton({.residual_tolerance = 1e-9});
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> uniform(0.0, 45.0);
  for (MassScheme scheme : {MassScheme::kStiffness, MassScheme::kAdaptiveTimeStep}) {
    SCOPED_TRACE(ToString(scheme));
    DynamicRelaxationOptions o;
    o.residual_tolerance = 1e-9;
    o.mass_scheme = scheme;
    o.back_step = true;
    const DynamicRelaxation dr(o);
    int agree = 0;
    for (int trial = 0; trial < kCases; ++trial) {
      Eigen::VectorXd forces(24);
      for (int c = 0; c < 24; ++c) forces[c] = uniform(rng);
      const EquilibriumResult a = dr.Solve(ball, forces);
      const EquilibriumResult b = newton.Solve(ball, forces);
      ASSERT_TRUE(a.converged()) << "trial " << trial << ": " << a.BriefReport();
      ASSERT_TRUE(b.converged()) << "trial " << trial << ": " << b.BriefReport();
      const double distance = AlignedMaxDistance(b.positions, a.positions);
      if (distance <= 1e-6) {
        ++agree;
        EXPECT_NEAR(Evaluate(ball, a.positions).score, Evaluate(ball, b.positions).score, 1e-7);
      } else {
        EXPECT_GT(distance, 1e-3) << "trial " << trial << ": the same equilibrium, inaccurate";
      }
    }
    EXPECT_GE(agree, kCases - kMaxDifferent);
  }
}

// The same comparison on another structure: a 12-strut prism (24 nodes, 36 cables) under random
// forces, from its untwisted start.
TEST(SolverAgreement, DrNewtonAndCeresAgreeOnATwelveStrutPrism) {
  const Structure prism = RegularPrism({.num_struts = 12});
  EquilibriumSolverOptions options;
  options.dr.residual_tolerance = 1e-9;
  std::vector<std::string> names = {"dr", "newton"};
#ifdef TENSEGRITY_WITH_CERES
  names.push_back("ceres");
#endif
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> uniform(0.0, 20.0);
  int different = 0;
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd forces(prism.num_cables());
    for (int c = 0; c < forces.size(); ++c) forces[c] = uniform(rng);
    std::vector<EquilibriumResult> results;
    for (const auto& name : names) {
      results.push_back(MakeEquilibriumSolver(name, options)->Solve(prism, forces));
      ASSERT_TRUE(results.back().converged()) << name << ": " << results.back().BriefReport();
    }
    for (size_t s = 0; s < names.size(); ++s) {
      if (s == 1) continue;
      const double distance = AlignedMaxDistance(results[1].positions, results[s].positions);
      if (distance > 1e-3) {
        ++different;
        std::cout << "[ different ] prism trial " << trial << ": " << names[s] << " vs newton, "
                  << distance << " m apart\n";
      } else {
        EXPECT_LT(distance, 1e-6) << names[s] << " vs newton, prism trial " << trial;
      }
    }
  }
  EXPECT_LE(different, 1);
}

// The NTRT models (loaded from YAML) under zero and random actuation. 6BarSphere's rods lie along
// the coordinate axes: the regression case for the Ceres SphereManifold pole workaround.
TEST(SolverAgreement, DrNewtonAndCeresAgreeOnTheNtrtModels) {
  EquilibriumSolverOptions options;
  options.dr.residual_tolerance = 1e-8;
  std::vector<std::string> names = {"dr", "newton"};
#ifdef TENSEGRITY_WITH_CERES
  names.push_back("ceres");
#endif
  for (const std::string model : {"3Prism", "12BarCube", "6BarSphere", "SuperBall"}) {
    const Structure structure =
        LoadNtrtYaml(std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/" + model + ".yaml");
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> uniform(0.0, 10.0);
    for (int trial = 0; trial < 3; ++trial) {
      Eigen::VectorXd forces = Eigen::VectorXd::Zero(structure.num_cables());
      if (trial > 0) {
        for (int c = 0; c < forces.size(); ++c) forces[c] = uniform(rng);
      }
      std::vector<EquilibriumResult> results;
      for (const auto& name : names) {
        results.push_back(MakeEquilibriumSolver(name, options)->Solve(structure, forces));
        ASSERT_TRUE(results.back().converged())
            << model << ", trial " << trial << ", " << name << ": " << results.back().BriefReport();
      }
      for (size_t s = 0; s < names.size(); ++s) {
        EXPECT_LT((results[s].cable_lengths - results[1].cable_lengths).cwiseAbs().maxCoeff(), 1e-7)
            << model << ", trial " << trial << ": " << names[s] << " vs newton";
      }
    }
  }
}

}  // namespace
}  // namespace tensegrity
