// Load a robot from an NTRT YAML structure file, find its equilibrium under some actuation with
// Newton's method, and compute the exact gradient of one (closed face, edge) distance of the score
// with respect to every cable's actuation force by one adjoint solve (optim/implicit_gradient.h).
// The gradient is checked here against a central finite difference through the solver.
//
//   ./ntrt_gradients [model.yaml [length_scale]]    (default: the NTRT 6-bar sphere in decimetres)
#include <cmath>
#include <iostream>
#include <string>

#include "formfind/evaluation.h"
#include "formfind/ntrt_yaml.h"
#include "optim/implicit_gradient.h"
#include "optim/newton_solver.h"

#ifndef TENSEGRITY_EXAMPLE_MODEL
#define TENSEGRITY_EXAMPLE_MODEL "6BarSphere.yaml"
#endif

int main(int argc, char** argv) {
  using namespace tensegrity;
  const std::string path = argc > 1 ? argv[1] : TENSEGRITY_EXAMPLE_MODEL;
  const double length_scale = argc > 2 ? std::stod(argv[2]) : 0.1;  // NTRT files: decimetres
  const Structure robot = LoadNtrtYaml(path, {.length_scale = length_scale});
  std::cout << path << ": " << robot.num_rods() << " rods, " << robot.num_cables() << " cables, "
            << robot.closed_faces().size() << " closed faces\n";
  if (robot.closed_faces().empty()) {
    std::cerr << "this robot has no closed cable triangle to stand on\n";
    return 1;
  }

  // A little actuation on every cable, more on the first one.
  Eigen::VectorXd forces = Eigen::VectorXd::Constant(robot.num_cables(), 1.0);
  forces[0] = 5.0;
  const NewtonSolver newton;
  const EquilibriumResult eq = newton.Solve(robot, forces);
  std::cout << "newton: " << eq.BriefReport() << "\n";
  if (!eq.converged()) return 1;

  // d(distance of the CoM to edge 0 of closed face 0)/dF, one entry per cable, m/N.
  const EdgeDistanceFunction distance(/*face=*/0, /*edge=*/0);
  const EquilibriumSensitivity sensitivity(robot, forces, eq.positions);
  if (!sensitivity.nonsingular()) {
    std::cerr << "the equilibrium is singular: no gradient\n";
    return 1;
  }
  const Eigen::VectorXd gradient = sensitivity.Gradient(distance);
  std::cout << distance.Name() << " = " << sensitivity.Value(distance) << " m\n";

  // The same derivative for cable 0 by a central difference through two more solves.
  const double h = 1e-3;  // N
  Eigen::VectorXd plus = forces, minus = forces;
  plus[0] += h;
  minus[0] -= h;
  const EquilibriumResult eq_plus = newton.Solve(robot, plus, {.start = eq.positions});
  const EquilibriumResult eq_minus = newton.Solve(robot, minus, {.start = eq.positions});
  if (!eq_plus.converged() || !eq_minus.converged()) return 1;
  const double fd = (distance.Evaluate(robot, eq_plus.positions, nullptr) -
                     distance.Evaluate(robot, eq_minus.positions, nullptr)) / (2 * h);
  std::cout << "d distance / d F_0: adjoint " << gradient[0] << " m/N, finite difference " << fd
            << " m/N\n";
  const bool agree = std::abs(gradient[0] - fd) <= 1e-4 * std::max(1.0, std::abs(fd)) + 1e-7;
  std::cout << (agree ? "gradients agree" : "gradients DISAGREE") << "\n";
  return agree ? 0 : 1;
}
