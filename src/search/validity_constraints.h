// The one set of physical validity constraints of the force search (docs: "Physical validity"),
// shared by every strategy: each constraint is a named function φ_k of the equilibrium's node
// positions with bounds lower_k <= φ_k(x) <= upper_k and an exact gradient (a PositionFunction of
// optim/implicit_gradient.h, so that its derivative in the forces comes from one
// EquilibriumSensitivity). The same list is
//  - the optimisers' constraints: two-sided rows for Ipopt (Bounds), one-sided rows
//    g_s = lower − φ <= 0 or φ − upper <= 0 for NLopt and the penalties of CMA-ES (Sides), and
//  - the validity test of a candidate (Violations > 0 at margin 0 means invalid).
// Adding a constraint (a node height above the support plane, a stability margin) is one more
// entry in BuildValidityConstraints; every strategy then sees it.
#pragma once

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"
#include "search/problem.h"

namespace tensegrity {

class PositionFunction;

// One constraint lower <= φ(x) <= upper; ±infinity for a side that is absent.
struct ValidityConstraint {
  std::string name;  // "rods 0 and 3 clearance", "cable 5 (n1-n7) length"
  std::shared_ptr<const PositionFunction> function;  // φ, m
  double lower = -std::numeric_limits<double>::infinity();  // m
  double upper = std::numeric_limits<double>::infinity();   // m
  std::vector<int> nodes;  // the nodes φ depends on (the sparsity of its gradient)
};

// The constraints of a problem, and their one-sided rows.
class ValidityConstraints {
 public:
  // One finite side of one constraint: g = lower − φ (upper == false) or φ − upper, <= 0 when
  // feasible.
  struct Side {
    int constraint = 0;  // index into constraints()
    bool upper = false;
    std::string name;    // "rods 0 and 3 clearance", "cable 5 (n1-n7) max length"
  };

  ValidityConstraints() = default;
  explicit ValidityConstraints(std::vector<ValidityConstraint> constraints);

  const std::vector<ValidityConstraint>& constraints() const { return constraints_; }
  const std::vector<Side>& sides() const { return sides_; }
  int size() const { return static_cast<int>(constraints_.size()); }
  int num_sides() const { return static_cast<int>(sides_.size()); }

  // φ_k(x) for every constraint, m. `positions` is 3 × #nodes.
  Eigen::VectorXd Values(const Structure& structure, const Positions& positions) const;
  // g_s for every side from the constraint values, m (<= 0 feasible).
  Eigen::VectorXd Violations(const Eigen::VectorXd& values) const;
  // The sides' Jacobian (#sides × n) from the constraints' one (#constraints × n).
  Eigen::MatrixXd SideJacobian(const Eigen::MatrixXd& jacobian) const;

 private:
  std::vector<ValidityConstraint> constraints_;
  std::vector<Side> sides_;
};

// The problem's constraints, `margin` (m, >= 0) tighter than the validity test (so that a point
// an optimiser leaves on a boundary still passes): every rod pair a < b keeps its axes at least
// r_a + r_b + validity.min_rod_clearance + margin apart (when validity.check_rod_clearance), then
// every actuated cable's length stays within [min_cable_length + margin, max_cable_length −
// margin] (when either is given). Throws std::invalid_argument for a negative margin.
ValidityConstraints BuildValidityConstraints(const SearchProblem& problem, double margin);

}  // namespace tensegrity
