#include "optim/implicit_gradient.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "common/random_forces.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"
#include "optim/newton_solver.h"

namespace tensegrity {
namespace {

using testing::RandomForces;

// Central differences of φ with respect to node positions.
Positions PositionFiniteDifferences(const PositionFunction& function, const Structure& structure,
                                    const Positions& x, double h) {
  Positions g(3, x.cols());
  for (int i = 0; i < x.cols(); ++i) {
    for (int d = 0; d < 3; ++d) {
      Positions plus = x, minus = x;
      plus(d, i) += h;
      minus(d, i) -= h;
      g(d, i) = (function.Evaluate(structure, plus, nullptr) -
                 function.Evaluate(structure, minus, nullptr)) / (2 * h);
    }
  }
  return g;
}

double RelativeError(const Eigen::VectorXd& value, const Eigen::VectorXd& reference) {
  return (value - reference).cwiseAbs().maxCoeff() / reference.cwiseAbs().maxCoeff();
}

TEST(PositionFunctions, MatchTheEvaluationModuleAndTheirFiniteDifferences) {
  const Structure ball = SixStrutBall();
  std::mt19937 rng(1);
  const Positions x = NewtonSolver().Solve(ball, RandomForces(&rng, 24)).positions;
  const Evaluation evaluation = Evaluate(ball, x);
  const EdgeDistanceFunction edge(evaluation.face, evaluation.edge);
  const RodAxisDistanceFunction gap(0, 2);
  const CableLengthFunction cable(5);
  EXPECT_NEAR(edge.Evaluate(ball, x, nullptr), evaluation.score, 1e-14);
  EXPECT_NEAR(gap.Evaluate(ball, x, nullptr), RodAxisDistance(ball, x, 0, 2), 1e-14);
  EXPECT_NEAR(cable.Evaluate(ball, x, nullptr), CableLengths(ball, x)[5], 1e-15);
  for (int f = 0; f < 8; ++f) {
    for (int e = 0; e < 3; ++e) {
      EXPECT_NEAR(EdgeDistanceFunction(f, e).Evaluate(ball, x, nullptr),
                  evaluation.distances[3 * f + e], 1e-14);
    }
  }
  for (const PositionFunction* function :
       std::vector<const PositionFunction*>{&edge, &gap, &cable}) {
    Positions analytic;
    function->Evaluate(ball, x, &analytic);
    const Positions numeric = PositionFiniteDifferences(*function, ball, x, 1e-6);
    EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-8) << function->Name();
  }
}

TEST(PositionFunctions, RejectIndicesOutOfRange) {
  const Structure ball = SixStrutBall();
  const Positions& x = ball.initial_positions();
  EXPECT_THROW(EdgeDistanceFunction(8, 0).Evaluate(ball, x, nullptr), std::invalid_argument);
  EXPECT_THROW(EdgeDistanceFunction(0, 3).Evaluate(ball, x, nullptr), std::invalid_argument);
  EXPECT_THROW(RodAxisDistanceFunction(1, 1).Evaluate(ball, x, nullptr), std::invalid_argument);
  EXPECT_THROW(CableLengthFunction(24).Evaluate(ball, x, nullptr), std::invalid_argument);
}

// The gradients with respect to the 24 forces equal central differences through tight Newton
// solves. Force vectors with a cable within 1e-4 m of its rest length are skipped (E is only C¹
// there, so a difference quotient straddling the kink is not a derivative); the test asserts
// that most are used.
TEST(EquilibriumSensitivity, GradientsEqualCentralFiniteDifferencesOfTightNewtonSolves) {
  const Structure ball = SixStrutBall();
  const NewtonSolver solver({.residual_tolerance = 1e-11});
  std::mt19937 rng(42);
  const double h = 3e-3;  // N
  int checked = 0;
  for (int trial = 0; trial < 6; ++trial) {
    const Eigen::VectorXd forces = RandomForces(&rng, 24);
    const EquilibriumResult base = solver.Solve(ball, forces);
    ASSERT_TRUE(base.converged());
    const double rest = ball.cable(0).rest_length;
    if ((base.cable_lengths.array() - rest).abs().minCoeff() < 1e-4) continue;
    ++checked;
    const EquilibriumSensitivity sensitivity(ball, forces, base.positions);
    ASSERT_TRUE(sensitivity.nonsingular());
    EXPECT_EQ(sensitivity.stability(), Stability::kStable);
    const Evaluation evaluation = Evaluate(ball, base.positions);
    const RodClearance clearance = MinimumRodClearance(ball, base.positions);
    const EdgeDistanceFunction edge(evaluation.face, evaluation.edge);
    const RodAxisDistanceFunction gap(clearance.rod_a, clearance.rod_b);
    const CableLengthFunction cable(trial % 24);
    const std::vector<const PositionFunction*> functions = {&edge, &gap, &cable};
    const Eigen::MatrixXd together = sensitivity.Gradients(functions);
    for (size_t k = 0; k < functions.size(); ++k) {
      const Eigen::VectorXd gradient = sensitivity.Gradient(*functions[k]);
      Eigen::VectorXd numeric(24);
      for (int c = 0; c < 24; ++c) {
        Eigen::VectorXd plus = forces, minus = forces;
        plus[c] += h;
        minus[c] -= h;
        const EquilibriumResult p = solver.Solve(ball, plus, {.start = base.positions});
        const EquilibriumResult m = solver.Solve(ball, minus, {.start = base.positions});
        ASSERT_TRUE(p.converged() && m.converged());
        numeric[c] = (functions[k]->Evaluate(ball, p.positions, nullptr) -
                      functions[k]->Evaluate(ball, m.positions, nullptr)) / (2 * h);
      }
      EXPECT_LT(RelativeError(gradient, numeric), 1e-5)
          << functions[k]->Name() << ", trial " << trial << "\nimplicit " << gradient.transpose()
          << "\nnumeric  " << numeric.transpose();
      EXPECT_LT((together.col(k) - gradient).cwiseAbs().maxCoeff(), 1e-14);
    }
  }
  EXPECT_GE(checked, 4);
}

TEST(EquilibriumSensitivity, CableLengthJacobianIsSymmetricNegativeSemidefiniteAndMatchesGradients) {
  const Structure ball = SixStrutBall();
  std::mt19937 rng(8);
  const Eigen::VectorXd forces = RandomForces(&rng, 24);
  const EquilibriumResult base = NewtonSolver().Solve(ball, forces);
  const EquilibriumSensitivity sensitivity(ball, forces, base.positions);
  const Eigen::MatrixXd jacobian = sensitivity.CableLengthJacobian();
  ASSERT_EQ(jacobian.rows(), 24);
  ASSERT_EQ(jacobian.cols(), 24);
  EXPECT_LT((jacobian - jacobian.transpose()).cwiseAbs().maxCoeff(),
            1e-10 * jacobian.cwiseAbs().maxCoeff());
  const Eigen::VectorXd eigenvalues =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (jacobian + jacobian.transpose()))
          .eigenvalues();
  EXPECT_LT(eigenvalues.maxCoeff(), 1e-10 * jacobian.cwiseAbs().maxCoeff());
  for (int c = 0; c < 24; c += 5) {
    EXPECT_LT((jacobian.row(c).transpose() - sensitivity.Gradient(CableLengthFunction(c)))
                  .cwiseAbs()
                  .maxCoeff(),
              1e-14);
  }
}

TEST(EquilibriumSensitivity, PositionJacobianReproducesGradientsAndHasNoRigidDrift) {
  const Structure ball = SixStrutBall();
  std::mt19937 rng(21);
  const Eigen::VectorXd forces = RandomForces(&rng, 24);
  const EquilibriumResult base = NewtonSolver().Solve(ball, forces);
  const EquilibriumSensitivity sensitivity(ball, forces, base.positions);
  const Eigen::MatrixXd jacobian = sensitivity.PositionJacobian();
  ASSERT_EQ(jacobian.rows(), 36);
  ASSERT_EQ(jacobian.cols(), 24);
  const EdgeDistanceFunction edge(2, 1);
  Positions node_gradient;
  edge.Evaluate(ball, sensitivity.positions(), &node_gradient);
  const Eigen::Map<const Eigen::VectorXd> flat(node_gradient.data(), 36);
  const Eigen::VectorXd chained = jacobian.transpose() * flat;
  EXPECT_LT(RelativeError(chained, sensitivity.Gradient(edge)), 1e-10);
  // Equal rod masses: the centre of mass is the mean node; it does not move.
  for (int c = 0; c < 24; ++c) {
    const Eigen::Map<const Eigen::Matrix3Xd> column(jacobian.col(c).data(), 3, 12);
    EXPECT_LT(column.rowwise().sum().norm(), 1e-12);
  }
  // Rod lengths are kept to first order: (x_b − x_a)·(dx_b − dx_a) = 0.
  for (const Rod& rod : ball.rods()) {
    const Eigen::Vector3d axis =
        sensitivity.positions().col(rod.node_b) - sensitivity.positions().col(rod.node_a);
    for (int c = 0; c < 24; ++c) {
      const Eigen::Vector3d change =
          jacobian.block<3, 1>(3 * rod.node_b, c) - jacobian.block<3, 1>(3 * rod.node_a, c);
      EXPECT_LT(std::abs(axis.dot(change)), 1e-12);
    }
  }
}

TEST(EquilibriumSensitivity, SparsePathMatchesDensePath) {
  const Structure ball = SixStrutBall();
  std::mt19937 rng(33);
  const Eigen::VectorXd forces = RandomForces(&rng, 24);
  const EquilibriumResult base = NewtonSolver().Solve(ball, forces);
  const EquilibriumSensitivity dense(ball, forces, base.positions,
                                     {.linear_solver = LinearSolverType::kDense});
  const EquilibriumSensitivity sparse(ball, forces, base.positions,
                                      {.linear_solver = LinearSolverType::kSparse});
  const EdgeDistanceFunction edge(0, 0);
  EXPECT_LT(RelativeError(sparse.Gradient(edge), dense.Gradient(edge)), 1e-10);
  EXPECT_LT((sparse.CableLengthJacobian() - dense.CableLengthJacobian()).cwiseAbs().maxCoeff(),
            1e-10 * dense.CableLengthJacobian().cwiseAbs().maxCoeff());
  EXPECT_EQ(sparse.stability(), dense.stability());
}

// The height of one node: not invariant to rigid motions.
class NodeHeight final : public PositionFunction {
 public:
  double Evaluate(const Structure& structure, const Positions& positions,
                  Positions* gradient) const override {
    if (gradient != nullptr) {
      gradient->setZero(3, structure.num_nodes());
      (*gradient)(2, 0) = 1;
    }
    return positions(2, 0);
  }
  std::string Name() const override { return "height of node 0"; }
};

TEST(EquilibriumSensitivity, RefusesAFunctionThatRigidMotionsChange) {
  const Structure ball = SixStrutBall();
  const EquilibriumResult base = NewtonSolver().Solve(ball, Eigen::VectorXd::Constant(24, 5.0));
  const EquilibriumSensitivity sensitivity(ball, Eigen::VectorXd::Constant(24, 5.0), base.positions);
  try {
    sensitivity.Gradient(NodeHeight());
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("height of node 0"), std::string::npos) << error.what();
  }
}

TEST(EquilibriumSensitivity, RefusesPositionsThatAreNotAnEquilibrium) {
  const Structure ball = SixStrutBall();
  try {
    EquilibriumSensitivity(ball, Eigen::VectorXd::Zero(24), ball.initial_positions());
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("not an equilibrium"), std::string::npos)
        << error.what();
  }
  EXPECT_THROW(EquilibriumSensitivity(ball, Eigen::VectorXd::Zero(23), ball.initial_positions()),
               std::invalid_argument);
  EXPECT_THROW(EquilibriumSensitivity(ball, Eigen::VectorXd::Zero(24), ball.initial_positions(),
                                      {.max_residual = -1}),
               std::invalid_argument);
}

TEST(EquilibriumSensitivity, ReportsAMechanismAsSingularWithNanGradients) {
  const Structure ball = SixStrutBall({.rest_length = 2.0});  // every cable slack, no actuation
  const Eigen::VectorXd forces = Eigen::VectorXd::Zero(24);
  const EquilibriumSensitivity sensitivity(ball, forces, ball.initial_positions());
  EXPECT_FALSE(sensitivity.nonsingular());
  EXPECT_TRUE(sensitivity.Gradient(EdgeDistanceFunction(0, 0)).array().isNaN().all());
  EXPECT_TRUE(sensitivity.PositionJacobian().array().isNaN().all());
}

}  // namespace
}  // namespace tensegrity
