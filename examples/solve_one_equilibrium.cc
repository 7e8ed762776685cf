// The smallest useful program: relax the six-strut ball (paper Table 1) under some actuation
// forces, score the equilibrium, and print what a cable controller needs.
//
//   cmake -S examples -B build-examples && cmake --build build-examples
//   ./build-examples/solve_one_equilibrium
#include <iostream>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/structure.h"

int main() {
  using namespace tensegrity;
  const Structure ball = SixStrutBall();  // starts from the regular icosahedron

  // Pull cable 0 with 30 N and cable 5 with 10 N; the others only carry their elastic tension.
  Eigen::VectorXd forces = Eigen::VectorXd::Zero(ball.num_cables());
  forces[0] = 30.0;
  forces[5] = 10.0;

  const DynamicRelaxation dr({.time_step = 0.001, .nodal_mass = 1.0});
  const EquilibriumResult eq = dr.Solve(ball, forces);
  std::cout << "dynamic relaxation: " << eq.BriefReport() << "\n";
  if (!eq.converged()) return 1;

  const Evaluation ev = Evaluate(ball, eq.positions);
  std::cout << "score " << ev.score << " m: closed face " << ev.face << ", edge " << ev.edge
            << " (negative would mean the robot tips over that edge)\n";
  std::cout << "cable  length [m]  tension [N]\n";
  for (int c = 0; c < ball.num_cables(); ++c) {
    std::cout << ball.CableLabel(c) << "  " << eq.cable_lengths[c] << "  " << eq.cable_tensions[c]
              << "\n";
  }
  return 0;
}
