#include "optim/internal/dense_cholesky.h"

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "formfind/structure.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {
namespace {

using internal::DenseCholesky;

// A random symmetric positive definite n × n matrix with the zero blocks of a reduced Hessian
// (5 × 5 blocks, about half of the off-diagonal ones zero) and entries of mixed magnitude.
Eigen::MatrixXd RandomBlockSpd(int n, std::mt19937* rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      if ((i / 5 + j / 5) % 2 == 1 && (i / 5) != (j / 5)) continue;
      a(i, j) = unit(*rng) * std::pow(10.0, 2 * unit(*rng));
    }
  }
  Eigen::MatrixXd spd = a * a.transpose();
  spd.diagonal().array() += 1e-3;
  return spd;
}

Eigen::VectorXd RandomVectorWithZeros(int n, std::mt19937* rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) b[i] = (i % 7 == 3) ? 0.0 : unit(*rng) * 100;
  return b;
}

// Bit for bit (−0 and +0 aside): the lower triangle of the factors, and solves.
void ExpectSameFactorAndSolves(const Eigen::MatrixXd& h, const Eigen::VectorXd& b, int* compared) {
  const Eigen::LLT<Eigen::MatrixXd> eigen(h);
  const DenseCholesky ours(h);
  ASSERT_EQ(ours.info(), eigen.info()) << "n = " << h.rows();
  if (eigen.info() != Eigen::Success) return;
  const int n = static_cast<int>(h.rows());
  for (int j = 0; j < n; ++j) {
    for (int i = j; i < n; ++i) {
      ASSERT_EQ(ours.matrixLLT()(i, j), eigen.matrixLLT()(i, j))
          << "n = " << n << ", L(" << i << ", " << j << ")";
    }
  }
  const Eigen::VectorXd x_eigen = eigen.solve(b);
  const Eigen::VectorXd x_ours = ours.solve(b);
  for (int i = 0; i < n; ++i) ASSERT_EQ(x_ours[i], x_eigen[i]) << "n = " << n << ", x[" << i << "]";
  Eigen::MatrixXd rhs(n, 3);
  rhs << b, 2 * b, Eigen::VectorXd::LinSpaced(n, -1, 1);
  const Eigen::MatrixXd y_eigen = eigen.solve(rhs);
  const Eigen::MatrixXd y_ours = ours.solve(rhs);
  ASSERT_TRUE((y_ours.array() == y_eigen.array()).all()) << "n = " << n;
  ++*compared;
}

// The textbook Cholesky (each product subtracted in turn): the same matrix to rounding, but not
// the same bits as Eigen's (what makes the comparison above a test of the summation order).
Eigen::MatrixXd TextbookFactor(const Eigen::MatrixXd& h) {
  const int n = static_cast<int>(h.rows());
  Eigen::MatrixXd l = Eigen::MatrixXd::Zero(n, n);
  for (int k = 0; k < n; ++k) {
    double x = h(k, k);
    for (int j = 0; j < k; ++j) x -= l(k, j) * l(k, j);
    l(k, k) = std::sqrt(x);
    for (int i = k + 1; i < n; ++i) {
      double y = h(i, k);
      for (int j = 0; j < k; ++j) y -= l(i, j) * l(k, j);
      l(i, k) = y / l(k, k);
    }
  }
  return l;
}

TEST(DenseCholesky, GivesEigenLltsFactorAndSolvesBitForBitAtEverySizeUpTo40And64) {
  std::mt19937 rng(20261224);
  int compared = 0;
  int textbook_differs = 0;
  for (int n : {1, 2, 3, 4, 5, 7, 8, 9, 15, 16, 17, 23, 24, 25, 29, 30, 31, 32, 33, 40, 64}) {
    for (int trial = 0; trial < 4; ++trial) {
      const Eigen::MatrixXd h = RandomBlockSpd(n, &rng);
      ExpectSameFactorAndSolves(h, RandomVectorWithZeros(n, &rng), &compared);
      const Eigen::MatrixXd l = TextbookFactor(h);
      const Eigen::LLT<Eigen::MatrixXd> eigen(h);
      for (int j = 0; j < n; ++j) {
        for (int i = j; i < n; ++i) textbook_differs += l(i, j) != eigen.matrixLLT()(i, j);
      }
    }
  }
  EXPECT_EQ(compared, 21 * 4);
  EXPECT_GT(textbook_differs, 100);  // the order of the sums shows in the bits
}

TEST(DenseCholesky, RefusesWhatEigenLltRefusesAtTheSamePivot) {
  std::mt19937 rng(7);
  for (int n : {3, 24, 40}) {
    Eigen::MatrixXd h = RandomBlockSpd(n, &rng);
    // Indefinite: one direction of negative curvature.
    const Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(n, 1, 2);
    h -= 2 * (v.dot(h * v) / v.squaredNorm()) * (v * v.transpose()) / v.squaredNorm();
    const Eigen::LLT<Eigen::MatrixXd> eigen(h);
    const DenseCholesky ours(h);
    EXPECT_EQ(eigen.info(), Eigen::NumericalIssue) << "n = " << n;
    EXPECT_EQ(ours.info(), Eigen::NumericalIssue) << "n = " << n;
  }
  const DenseCholesky zero(Eigen::MatrixXd::Zero(4, 4));
  EXPECT_EQ(zero.info(), Eigen::NumericalIssue);
}

// The matrices it is for: the six-strut's reduced Hessian (24 coordinates) under random forces.
TEST(DenseCholesky, GivesEigenLltsBitsOnTheSixStrutsReducedHessians) {
  const Structure ball = SixStrutBall();
  const RodConfiguration configuration =
      RodConfigurationFromPositions(ball, ball.initial_positions());
  const Positions positions = NodePositions(ball, configuration);
  const TangentSpace tangent(ball, configuration);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> force(0.0, 45.0);
  int compared = 0;
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::VectorXd actuation(ball.num_cables());
    for (int c = 0; c < ball.num_cables(); ++c) actuation[c] = force(rng);
    Positions node_gradient;
    EnergyAndNodeGradient(ball, actuation, positions, &node_gradient);
    Eigen::MatrixXd h = ReducedHessianDense(ball, actuation, positions, node_gradient,
                                            configuration, tangent);
    // Shifted positive definite where the curvature terms make it indefinite.
    const double lowest = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(h).eigenvalues()[0];
    if (lowest <= 0) h.diagonal().array() += 1.0 - lowest;
    ASSERT_EQ(h.rows(), 24);
    ExpectSameFactorAndSolves(h, RandomVectorWithZeros(24, &rng), &compared);
  }
  EXPECT_EQ(compared, 20);
}

}  // namespace
}  // namespace tensegrity
