// The thread-safety check every equilibrium solver passes: one solver instance shared by several
// threads gives the same results as serial solves (EquilibriumSolver::Solve is const and holds
// no mutable state).
#pragma once

#include <cstddef>
#include <thread>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "formfind/equilibrium.h"
#include "formfind/structure.h"

namespace tensegrity::testing {

// Solves every force vector serially, then again with `threads` threads sharing `solver`
// (thread t takes vectors t, t + threads, ...), and expects bit-identical positions and equal
// iteration counts.
inline void ExpectSameResultsWhenSharedBetweenThreads(const EquilibriumSolver& solver,
                                                       const Structure& structure,
                                                       const std::vector<Eigen::VectorXd>& forces,
                                                       int threads) {
  std::vector<EquilibriumResult> serial;
  for (const Eigen::VectorXd& f : forces) serial.push_back(solver.Solve(structure, f));
  std::vector<EquilibriumResult> parallel(forces.size());
  std::vector<std::thread> workers;
  for (int t = 0; t < threads; ++t) {
    workers.emplace_back([&, t] {
      for (std::size_t k = t; k < forces.size(); k += threads) parallel[k] = solver.Solve(structure, forces[k]);
    });
  }
  for (std::thread& worker : workers) worker.join();
  for (std::size_t k = 0; k < forces.size(); ++k) {
    EXPECT_EQ(parallel[k].positions, serial[k].positions) << "force vector " << k;
    EXPECT_EQ(parallel[k].iterations, serial[k].iterations) << "force vector " << k;
  }
}

}  // namespace tensegrity::testing
