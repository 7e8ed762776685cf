// Helpers shared by the search tests: the paper's problem on the six-strut ball, and solvers
// that wrap dynamic relaxation to record or sabotage what they are asked to solve.
#pragma once

#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/dynamic_relaxation.h"
#include "formfind/structure.h"
#include "optim/grounded_statics.h"
#include "optim/newton_solver.h"
#include "search/problem.h"
#include "search/strategy_registry.h"

namespace tensegrity::testing {

// The paper's problem: the six-strut ball (Table 1), forces in [0, 45] N, dynamic relaxation
// with the paper's defaults (or `dr`), rod clearance checked.
inline SearchProblem BallProblem(const DynamicRelaxationOptions& dr = {}) {
  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = std::make_shared<const DynamicRelaxation>(dr);
  return problem;
}

// The same problem solved by Newton's method (exact statics, as the gradient strategies need).
inline SearchProblem NewtonBallProblem() {
  SearchProblem problem = BallProblem();
  problem.solver = std::make_shared<const NewtonSolver>();
  return problem;
}

// `problem` on the six-strut ball with 0.3 kg rods under gravity, standing on closed face 0: the
// grounded Newton solver (to 1e-12 N), the score on that face's edges.
inline SearchProblem OnTheGround(SearchProblem problem) {
  MassModel masses;
  masses.gravity = Eigen::Vector3d(0, 0, -9.81);
  problem.structure =
      std::make_shared<const Structure>(SixStrutBall({.rod_mass = 0.3}).WithMassModel(masses));
  GroundedStaticsOptions grounded;
  grounded.support_nodes = ClosedFaceNodes(*problem.structure, 0);
  grounded.residual_tolerance = 1e-12;
  problem.solver = std::make_shared<const GroundedNewtonSolver>(grounded);
  problem.objective = {.support_face = 0};
  return problem;
}

// Dynamic relaxation that records every actuation vector it is asked to solve (thread-safe).
class RecordingRelaxation : public DynamicRelaxation {
 public:
  using DynamicRelaxation::DynamicRelaxation;
  std::vector<Eigen::VectorXd> actuations() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return actuations_;
  }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      actuations_.push_back(actuation);
    }
    return DynamicRelaxation::DoSolve(structure, actuation, start, control);
  }

 private:
  mutable std::mutex mutex_;
  mutable std::vector<Eigen::VectorXd> actuations_;
};

// Dynamic relaxation that throws std::runtime_error("sabotaged: cable 0 force X") when the
// first cable's actuation is above `threshold` N: a stand-in for a solver's internal error.
class SabotagedRelaxation : public DynamicRelaxation {
 public:
  explicit SabotagedRelaxation(double threshold) : threshold_(threshold) {}

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override {
    if (actuation[0] > threshold_) {
      throw std::runtime_error("sabotaged: cable 0 force " + std::to_string(actuation[0]));
    }
    return DynamicRelaxation::DoSolve(structure, actuation, start, control);
  }

 private:
  double threshold_;
};

// Bitwise equality of two doubles (NaN equals NaN of the same bits; 0.0 differs from -0.0).
// Whether this build has the strategy `name` (MakeStrategy builds it with default options).
inline bool Buildable(const std::string& name) {
  try {
    MakeStrategy(name, {});
    return true;
  } catch (const std::invalid_argument&) {
    return false;
  }
}

inline bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

inline bool SameBits(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  if (a.size() != b.size()) return false;
  for (Eigen::Index i = 0; i < a.size(); ++i) {
    if (!SameBits(a[i], b[i])) return false;
  }
  return true;
}

}  // namespace tensegrity::testing
