#include "search/validity_constraints.h"

#include <cmath>
#include <stdexcept>
#include <utility>

#include "optim/implicit_gradient.h"

namespace tensegrity {

ValidityConstraints::ValidityConstraints(std::vector<ValidityConstraint> constraints)
    : constraints_(std::move(constraints)) {
  for (int k = 0; k < size(); ++k) {
    const ValidityConstraint& c = constraints_[k];
    // A two-sided constraint on a length reads "<label> min length" / "<label> max length".
    const bool two_sided = std::isfinite(c.lower) && std::isfinite(c.upper);
    std::string stem = c.name, tail;
    if (stem.size() > 7 && stem.compare(stem.size() - 7, 7, " length") == 0) {
      stem.resize(stem.size() - 7);
      tail = " length";
    }
    if (std::isfinite(c.lower)) {
      sides_.push_back({k, false, tail.empty() ? c.name : stem + " min" + tail});
    }
    if (std::isfinite(c.upper)) {
      sides_.push_back({k, true, tail.empty() ? c.name + (two_sided ? " max" : "")
                                              : stem + " max" + tail});
    }
  }
}

Eigen::VectorXd ValidityConstraints::Values(const Structure& structure,
                                            const Positions& positions) const {
  Eigen::VectorXd values(size());
  for (int k = 0; k < size(); ++k) {
    values[k] = constraints_[k].function->Evaluate(structure, positions, nullptr);
  }
  return values;
}

Eigen::VectorXd ValidityConstraints::Violations(const Eigen::VectorXd& values) const {
  Eigen::VectorXd g(num_sides());
  for (int s = 0; s < num_sides(); ++s) {
    const Side& side = sides_[s];
    const ValidityConstraint& c = constraints_[side.constraint];
    g[s] = side.upper ? values[side.constraint] - c.upper : c.lower - values[side.constraint];
  }
  return g;
}

Eigen::MatrixXd ValidityConstraints::SideJacobian(const Eigen::MatrixXd& jacobian) const {
  Eigen::MatrixXd sides(num_sides(), jacobian.cols());
  for (int s = 0; s < num_sides(); ++s) {
    sides.row(s) = (sides_[s].upper ? 1.0 : -1.0) * jacobian.row(sides_[s].constraint);
  }
  return sides;
}

ValidityConstraints BuildValidityConstraints(const SearchProblem& problem, double margin) {
  if (!(margin >= 0 && std::isfinite(margin))) {
    throw std::invalid_argument("constraint margin = " + std::to_string(margin) +
                                " m; must be finite and >= 0");
  }
  const Structure& structure = *problem.structure;
  std::vector<ValidityConstraint> list;
  if (problem.validity.check_rod_clearance) {
    for (int a = 0; a < structure.num_rods(); ++a) {
      for (int b = a + 1; b < structure.num_rods(); ++b) {
        ValidityConstraint c;
        c.name = "rods " + std::to_string(a) + " and " + std::to_string(b) + " clearance";
        c.function = std::make_shared<RodAxisDistanceFunction>(a, b);
        c.lower = structure.rod(a).radius + structure.rod(b).radius +
                  problem.validity.min_rod_clearance + margin;
        c.nodes = {structure.rod(a).node_a, structure.rod(a).node_b, structure.rod(b).node_a,
                   structure.rod(b).node_b};
        list.push_back(std::move(c));
      }
    }
  }
  const double lo = problem.validity.min_cable_length;
  const double hi = problem.validity.max_cable_length;
  if (!std::isnan(lo) || !std::isnan(hi)) {
    for (int i = 0; i < problem.dimension(); ++i) {
      const int cable = problem.actuated_cables.empty() ? i : problem.actuated_cables[i];
      ValidityConstraint c;
      c.name = structure.CableLabel(cable) + " length";
      c.function = std::make_shared<CableLengthFunction>(cable);
      if (!std::isnan(lo)) c.lower = lo + margin;
      if (!std::isnan(hi)) c.upper = hi - margin;
      c.nodes = {structure.cable(cable).node_a, structure.cable(cable).node_b};
      list.push_back(std::move(c));
    }
  }
  return ValidityConstraints(std::move(list));
}

}  // namespace tensegrity
