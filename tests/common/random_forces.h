// Random actuation vectors for the solver tests.
#pragma once

#include <random>

#include <Eigen/Core>

namespace tensegrity::testing {

// n forces drawn uniformly from [lo, hi] N (default: the paper's [0, 45] N, Table 1).
inline Eigen::VectorXd RandomForces(std::mt19937* rng, int n, double lo = 0.0, double hi = 45.0) {
  std::uniform_real_distribution<double> uniform(lo, hi);
  Eigen::VectorXd f(n);
  for (int i = 0; i < n; ++i) f[i] = uniform(*rng);
  return f;
}

}  // namespace tensegrity::testing
