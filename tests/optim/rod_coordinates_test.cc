#include "optim/rod_coordinates.h"

#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <gtest/gtest.h>

#include "formfind/statics.h"
#include "formfind/structure.h"
#include "formfind/tower.h"

namespace tensegrity {
namespace {

double MaxDifference(const RodConfiguration& a, const RodConfiguration& b) {
  return std::max((a.centers - b.centers).cwiseAbs().maxCoeff(),
                  (a.directions - b.directions).cwiseAbs().maxCoeff());
}

// A rigid rotation by 1.2 rad (far beyond the linear regime) of the whole six-strut ball, given as
// the tangent step of the infinitesimal rotation times the angle: the corotational retraction
// keeps every cable length and rod direction of the rotated ball, the linear one does not.
TEST(CorotationalRetraction, FollowsALargeRigidRotationExactly) {
  const Structure ball = SixStrutBall();
  const RodConfiguration configuration =
      RodConfigurationFromPositions(ball, ball.initial_positions());
  const Positions positions = NodePositions(ball, configuration);
  const TangentSpace tangent(ball, configuration);
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, -0.5).normalized();
  const double angle = 1.2;
  const Eigen::VectorXd step = tangent.RigidMotions(ball, configuration).rightCols<3>() * (angle * axis);
  const CorotationalRetraction retraction(ball);
  const RodConfiguration moved = retraction.Retract(ball, tangent, configuration, positions, step);
  const Positions moved_positions = NodePositions(ball, moved);
  const Positions linear_positions = NodePositions(ball, tangent.Retract(configuration, step));
  const Eigen::VectorXd lengths = CableLengths(ball, positions);
  EXPECT_LT((CableLengths(ball, moved_positions) - lengths).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_GT((CableLengths(ball, linear_positions) - lengths).cwiseAbs().maxCoeff(), 1e-2);
  // The exact image: rotation about rod 0's centre.
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  const Eigen::Vector3d c0 = configuration.centers.col(0);
  for (int i = 0; i < ball.num_nodes(); ++i) {
    const Eigen::Vector3d expected = c0 + rotation * (positions.col(i) - c0);
    EXPECT_LT((moved_positions.col(i) - expected).norm(), 1e-10) << ball.node_names()[i];
  }
}

// To first order the corotational retraction is the linear one: their difference along t·δ
// shrinks like t² (so Newton's local quadratic convergence is kept).
TEST(CorotationalRetraction, AgreesWithTheLinearRetractionToFirstOrder) {
  const Structure tower = PrismTower({.num_stages = 3, .num_struts = 4});
  const RodConfiguration configuration =
      RodConfigurationFromPositions(tower, tower.initial_positions());
  const Positions positions = NodePositions(tower, configuration);
  const TangentSpace tangent(tower, configuration);
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  Eigen::VectorXd step(tangent.dimension());
  for (int i = 0; i < step.size(); ++i) step[i] = normal(rng);
  const CorotationalRetraction retraction(tower);
  double previous = 0;
  for (double t : {1e-1, 1e-2, 1e-3}) {
    const double difference =
        MaxDifference(retraction.Retract(tower, tangent, configuration, positions, t * step),
                      tangent.Retract(configuration, t * step));
    if (previous > 0) {
      EXPECT_LT(difference, 0.02 * previous) << "t = " << t;  // ~t²: 1/100 per decade
      EXPECT_GT(difference, 0.005 * previous) << "t = " << t;
    }
    previous = difference;
  }
  EXPECT_GT(previous, 0);
}

// A 3-stage, 4-strut prism tower at its initial positions under 0.5 N per cable: far from
// equilibrium, so the corotational retraction's second-order term is not small there.
struct TowerFarFromEquilibrium {
  const Structure tower = PrismTower({.num_stages = 3, .num_struts = 4});
  const Eigen::VectorXd actuation = Eigen::VectorXd::Constant(tower.num_cables(), 0.5);
  const RodConfiguration configuration =
      RodConfigurationFromPositions(tower, tower.initial_positions());
  const Positions positions = NodePositions(tower, configuration);
  Positions node_gradient;
  const double energy = EnergyAndNodeGradient(tower, actuation, positions, &node_gradient);
  const TangentSpace tangent{tower, configuration};
  const CorotationalRetraction retraction{tower};
};

// The model of E along the corotational retraction: the second derivative of
// φ(t) = E(Retract(t δ)) at t = 0 (central differences) is δᵀ (H + G) δ, H the reduced Hessian
// (the linear retraction's model) and G the retraction's SecondOrderTerm, for random steps on a
// tower far from equilibrium, where G is not small against H along them.
TEST(CorotationalRetraction, SecondOrderTermMakesTheHessianTheModelAlongItsPath) {
  const TowerFarFromEquilibrium far;
  const auto& [tower, actuation, configuration, positions, node_gradient, energy, tangent,
               retraction] = far;
  const Eigen::SparseMatrix<double> hessian = ReducedHessianSparse(
      tower, actuation, positions, node_gradient, configuration, tangent);
  const Eigen::SparseMatrix<double> term =
      retraction.SecondOrderTerm(tower, tangent, configuration, positions, node_gradient);
  ASSERT_EQ(term.rows(), tangent.reduced_dimension());
  EXPECT_LT((Eigen::MatrixXd(term) - Eigen::MatrixXd(term).transpose()).cwiseAbs().maxCoeff(),
            1e-9 * Eigen::MatrixXd(term).cwiseAbs().maxCoeff());
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 3; ++trial) {
    Eigen::VectorXd step(tangent.reduced_dimension());
    for (int i = 0; i < step.size(); ++i) step[i] = normal(rng);
    const Eigen::VectorXd full = tangent.Expand(step);
    const auto energy_at = [&](double t) {
      Positions gradient;
      return EnergyAndNodeGradient(
          tower, actuation,
          NodePositions(tower, retraction.Retract(tower, tangent, configuration, positions, t * full)),
          &gradient);
    };
    const double t = 1e-4;
    const double second = (energy_at(t) - 2 * energy + energy_at(-t)) / (t * t);
    const double linear_model = step.dot(hessian * step);
    const double model = linear_model + step.dot(term * step);
    EXPECT_NEAR(model, second, 1e-5 * std::abs(second)) << "trial " << trial;
    EXPECT_GT(std::abs(model - linear_model), 1e-3 * std::abs(second)) << "trial " << trial;
  }
}

// The second-order term as an operator (no assembly) gives the assembled matrix's products, on
// a tower far from equilibrium (G not small) and for a gauge that pins a direction coordinate.
TEST(CorotationalRetraction, SecondOrderOperatorAppliesTheAssembledTerm) {
  const TowerFarFromEquilibrium far;
  const auto& [tower, actuation, configuration, positions, node_gradient, energy, tangent,
               retraction] = far;
  const Eigen::SparseMatrix<double> term =
      retraction.SecondOrderTerm(tower, tangent, configuration, positions, node_gradient);
  const CorotationalRetraction::SecondOrderOperator op =
      retraction.SecondOrderOperatorAt(tower, tangent, configuration, positions, node_gradient);
  std::mt19937 rng(9);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 3; ++trial) {
    Eigen::VectorXd v(tangent.reduced_dimension());
    for (int i = 0; i < v.size(); ++i) v[i] = normal(rng);
    const Eigen::VectorXd expected = term * v;
    const Eigen::VectorXd product = op.Apply(v);
    ASSERT_EQ(product.size(), expected.size());
    EXPECT_GT(expected.norm(), 0);
    EXPECT_LT((product - expected).norm(), 1e-12 * expected.norm()) << "trial " << trial;
  }
}

// The sparse Cholesky factor (of H permuted once by CHOLMOD's ordering, then factorised as it
// is) solves (H + shift I) y = b: checked against Eigen's dense LLᵀ of the same matrix, for one
// and for several right-hand sides, and it reports an indefinite H as not positive definite.
TEST(ReducedHessian, SparseCholeskySolvesTheShiftedSystemAndRejectsIndefiniteOnes) {
  const Structure tower = PrismTower({.num_stages = 4, .num_struts = 4});
  const Eigen::VectorXd actuation = Eigen::VectorXd::Constant(tower.num_cables(), 2.0);
  const RodConfiguration start = RodConfigurationFromPositions(tower, tower.initial_positions());
  const Positions positions = NodePositions(tower, start);
  Positions node_gradient;
  EnergyAndNodeGradient(tower, actuation, positions, &node_gradient);
  const TangentSpace tangent(tower, start);
  ReducedHessian hessian(true);
  hessian.Assemble(tower, actuation, positions, node_gradient, start, tangent);
  const Eigen::MatrixXd dense = Eigen::MatrixXd(hessian.sparse_matrix());
  const double scale = hessian.MaxAbsDiagonal();
  const double smallest = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(dense).eigenvalues()[0];
  ASSERT_LT(smallest, 0);  // far from equilibrium: indefinite
  EXPECT_FALSE(hessian.FactorizeCholesky(0.0));
  const double shift = -smallest + 1e-2 * scale;
  ASSERT_TRUE(hessian.FactorizeCholesky(shift));
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd rhs(dense.rows(), 3);
  for (Eigen::Index i = 0; i < rhs.size(); ++i) rhs.data()[i] = normal(rng);
  const Eigen::MatrixXd shifted =
      dense + shift * Eigen::MatrixXd::Identity(dense.rows(), dense.cols());
  const Eigen::MatrixXd expected = shifted.llt().solve(rhs);
  const Eigen::MatrixXd solved = hessian.Solve(rhs);
  EXPECT_LT((solved - expected).norm(), 1e-10 * expected.norm());
  const Eigen::VectorXd one = hessian.Solve(Eigen::VectorXd(rhs.col(1)));
  EXPECT_LT((one - expected.col(1)).norm(), 1e-10 * expected.col(1).norm());
}

// A tangent space built with a previous one keeps that one's gauge after a small move (so the
// sparse pattern, and its symbolic analysis, stay), and that gauge still removes the rigid
// motions: their generators restricted to the pinned coordinates have full rank 6.
TEST(TangentSpace, KeepsThePreviousGaugeWhileItStillStopsTheSpin) {
  const Structure tower = PrismTower({.num_stages = 4, .num_struts = 4});
  const RodConfiguration start = RodConfigurationFromPositions(tower, tower.initial_positions());
  const TangentSpace first(tower, start);
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  Eigen::VectorXd step(first.dimension());
  for (int i = 0; i < step.size(); ++i) step[i] = 0.05 * normal(rng);
  const RodConfiguration moved = first.Retract(start, step);
  const TangentSpace kept(tower, moved, first);
  EXPECT_EQ(kept.reduced_index(), first.reduced_index());
  EXPECT_EQ(kept.reduced_dimension(), first.reduced_dimension());
  const Eigen::MatrixXd motions = kept.RigidMotions(tower, moved);
  Eigen::MatrixXd pinned(6, 6);
  int row = 0;
  for (int i = 0; i < kept.dimension(); ++i) {
    if (kept.reduced_index()[i] < 0) pinned.row(row++) = motions.row(i);
  }
  ASSERT_EQ(row, 6);
  const Eigen::VectorXd singular = Eigen::JacobiSVD<Eigen::MatrixXd>(pinned).singularValues();
  EXPECT_GT(singular.minCoeff(), 1e-3 * singular.maxCoeff());
}

// The sparse assembly's pattern (built from the rods' adjacency) and values are exactly those of
// ReducedHessianSparse (triplets), on the first assembly and on a later one at another
// configuration.
TEST(ReducedHessian, SparseAssemblyEqualsTheTripletAssemblyExactly) {
  const Structure tower = PrismTower({.num_stages = 4, .num_struts = 4});
  const Eigen::VectorXd actuation = Eigen::VectorXd::Constant(tower.num_cables(), 2.0);
  const RodConfiguration start = RodConfigurationFromPositions(tower, tower.initial_positions());
  const TangentSpace first(tower, start);
  Eigen::VectorXd step = Eigen::VectorXd::Zero(first.dimension());
  for (int i = 0; i < step.size(); ++i) step[i] = 0.01 * std::sin(1.0 + i);
  ReducedHessian hessian(true);
  for (const RodConfiguration& configuration : {start, first.Retract(start, step)}) {
    const TangentSpace tangent(tower, configuration, first);
    const Positions positions = NodePositions(tower, configuration);
    Positions node_gradient;
    EnergyAndNodeGradient(tower, actuation, positions, &node_gradient);
    hessian.Assemble(tower, actuation, positions, node_gradient, configuration, tangent);
    const Eigen::SparseMatrix<double> expected =
        ReducedHessianSparse(tower, actuation, positions, node_gradient, configuration, tangent);
    EXPECT_EQ(hessian.sparse_matrix().nonZeros(), expected.nonZeros());
    EXPECT_EQ(Eigen::MatrixXd(hessian.sparse_matrix()), Eigen::MatrixXd(expected));
  }
}

// The reduced Hessian by the general products of its definition, Σ_c J_cᵀ K_c J_c with the node
// Jacobians [C | ±(l/2) B] of the tangent space (K_c = t' n nᵀ + t/l (I − n nᵀ)) and the sphere's
// curvature −(u · ∂E/∂u) I₂ on each direction block, gathered to the free coordinates.
Eigen::MatrixXd HessianByGeneralProducts(const Structure& structure,
                                         const Eigen::VectorXd& actuation,
                                         const Positions& positions, const Positions& node_gradient,
                                         const RodConfiguration& configuration,
                                         const TangentSpace& tangent) {
  using Matrix35 = Eigen::Matrix<double, 3, 5>;
  using Matrix55 = Eigen::Matrix<double, 5, 5>;
  Eigen::MatrixXd full = Eigen::MatrixXd::Zero(tangent.dimension(), tangent.dimension());
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const Eigen::Vector3d delta = positions.col(cable.node_b) - positions.col(cable.node_a);
    const double length = delta.norm();
    if (!(length > 0)) continue;
    const Eigen::Vector3d n = delta / length;
    const double stretch = length - cable.rest_length;
    const double tension = actuation[c] + (stretch > 0 ? cable.stiffness * stretch : 0.0);
    const double slope = stretch > 0 ? cable.stiffness : 0.0;
    const Eigen::Matrix3d nn = n * n.transpose();
    const Eigen::Matrix3d k = slope * nn + (tension / length) * (Eigen::Matrix3d::Identity() - nn);
    const int ra = structure.RodOfNode(cable.node_a), rb = structure.RodOfNode(cable.node_b);
    const Matrix35 ja = tangent.NodeJacobian(structure, cable.node_a);
    const Matrix35 jb = tangent.NodeJacobian(structure, cable.node_b);
    const Matrix35 kja = k * ja;
    const Matrix35 kjb = k * jb;
    const Matrix55 cross = -(ja.transpose() * kjb);
    full.block<5, 5>(5 * ra, 5 * ra) += Matrix55(ja.transpose() * kja);
    full.block<5, 5>(5 * rb, 5 * rb) += Matrix55(jb.transpose() * kjb);
    full.block<5, 5>(5 * ra, 5 * rb) += cross;
    full.block<5, 5>(5 * rb, 5 * ra) += Matrix55(cross.transpose());
  }
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d grad_u =
        0.5 * rod.length * (node_gradient.col(rod.node_b) - node_gradient.col(rod.node_a));
    Matrix55 curvature = Matrix55::Zero();
    curvature(3, 3) = curvature(4, 4) = -configuration.directions.col(r).dot(grad_u);
    full.block<5, 5>(5 * r, 5 * r) += curvature;
  }
  std::vector<int> free;
  for (int i = 0; i < tangent.dimension(); ++i) {
    if (tangent.reduced_index()[i] >= 0) free.push_back(i);
  }
  Eigen::MatrixXd reduced(free.size(), free.size());
  for (int j = 0; j < reduced.cols(); ++j) {
    for (int i = 0; i < reduced.rows(); ++i) reduced(i, j) = full(free[i], free[j]);
  }
  return reduced;
}

// The dense reduced Hessian (assembled straight into the free coordinates) is bit for bit that of
// the general products and the full one's free rows and columns (rod 0 and the spin's gauge rod have pinned coordinates), at the initial
// positions and after a step, with taut and slack cables.
TEST(ReducedHessian, DenseAssemblyEqualsTheFullHessiansFreeBlockExactly) {
  for (const Structure& structure :
       {SixStrutBall(), PrismTower({.num_stages = 3, .num_struts = 3})}) {
    const Eigen::VectorXd actuation =
        Eigen::VectorXd::LinSpaced(structure.num_cables(), 0.5, 20.0);
    const RodConfiguration start =
        RodConfigurationFromPositions(structure, structure.initial_positions());
    const TangentSpace first(structure, start);
    Eigen::VectorXd step = Eigen::VectorXd::Zero(first.dimension());
    for (int i = 0; i < step.size(); ++i) step[i] = 0.05 * std::sin(1.0 + i);
    for (const RodConfiguration& configuration : {start, first.Retract(start, step)}) {
      const TangentSpace tangent(structure, configuration);
      const Positions positions = NodePositions(structure, configuration);
      Positions node_gradient;
      EnergyAndNodeGradient(structure, actuation, positions, &node_gradient);
      const Eigen::MatrixXd full =
          FullHessianDense(structure, actuation, positions, node_gradient, configuration, tangent);
      const Eigen::MatrixXd reduced = ReducedHessianDense(structure, actuation, positions,
                                                          node_gradient, configuration, tangent);
      std::vector<int> free;
      for (int i = 0; i < tangent.dimension(); ++i) {
        if (tangent.reduced_index()[i] >= 0) free.push_back(i);
      }
      const Eigen::MatrixXd reference = HessianByGeneralProducts(
          structure, actuation, positions, node_gradient, configuration, tangent);
      ASSERT_EQ(reduced.rows(), static_cast<int>(free.size()));
      ASSERT_EQ(reference.rows(), reduced.rows());
      for (int j = 0; j < reduced.cols(); ++j) {
        for (int i = 0; i < reduced.rows(); ++i) {
          ASSERT_EQ(reduced(i, j), reference(i, j))
              << "entry (" << i << ", " << j << ") against the general products";
        }
      }
      ASSERT_EQ(reduced.cols(), static_cast<int>(free.size()));
      for (int j = 0; j < reduced.cols(); ++j) {
        for (int i = 0; i < reduced.rows(); ++i) {
          ASSERT_EQ(reduced(i, j), full(free[i], free[j])) << "entry (" << i << ", " << j << ")";
        }
      }
      EXPECT_GT(reduced.cwiseAbs().maxCoeff(), 0.0);
    }
  }
}

// ReducedHessianDenseInto, into one reused matrix (stale entries from the previous call), is the
// general products' Hessian bit for bit at random configurations with random forces, both where
// the spin's gauge pins a direction (every centre frame the identity: the reduced sums) and
// where it pins a centre (that rod's blocks by the general products); TangentSpace::Rebuild and
// PullBackReduced give what a fresh tangent space and Reduce(PullBack) give.
TEST(ReducedHessian, ReusedDenseAssemblyEqualsTheGeneralProductsWithEitherGauge) {
  std::mt19937_64 random(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  int centre_gauges = 0, direction_gauges = 0;
  for (const Structure& structure :
       {SixStrutBall(), PrismTower({.num_stages = 2, .num_struts = 4})}) {
    Eigen::MatrixXd reused;
    const RodConfiguration start =
        RodConfigurationFromPositions(structure, structure.initial_positions());
    TangentSpace rebuilt(structure, start);
    Eigen::VectorXd reduced_gradient;
    for (int trial = 0; trial < 30; ++trial) {
      Eigen::VectorXd actuation(structure.num_cables());
      for (int c = 0; c < actuation.size(); ++c) actuation[c] = 20.0 * (1.0 + unit(random));
      Eigen::VectorXd step(5 * structure.num_rods());
      for (int i = 0; i < step.size(); ++i) step[i] = 0.1 * unit(random);
      const RodConfiguration configuration = TangentSpace(structure, start).Retract(start, step);
      const TangentSpace tangent(structure, configuration);
      rebuilt.Rebuild(structure, configuration);
      ASSERT_EQ(rebuilt.reduced_index(), tangent.reduced_index());
      bool identity_frames = true;
      for (int r = 0; r < structure.num_rods(); ++r) {
        ASSERT_EQ(rebuilt.center_frame(r), tangent.center_frame(r));
        ASSERT_EQ(rebuilt.direction_basis(r), tangent.direction_basis(r));
        identity_frames = identity_frames && tangent.center_frame(r) == Eigen::Matrix3d::Identity();
      }
      ++(identity_frames ? direction_gauges : centre_gauges);
      const Positions positions = NodePositions(structure, configuration);
      Positions node_gradient;
      EnergyAndNodeGradient(structure, actuation, positions, &node_gradient);
      rebuilt.PullBackReduced(structure, node_gradient, &reduced_gradient);
      const Eigen::VectorXd expected = tangent.Reduce(tangent.PullBack(structure, node_gradient));
      ASSERT_EQ(reduced_gradient.size(), expected.size());
      for (int i = 0; i < expected.size(); ++i) ASSERT_EQ(reduced_gradient[i], expected[i]);
      ReducedHessianDenseInto(structure, actuation, positions, node_gradient, configuration,
                              rebuilt, &reused);
      const Eigen::MatrixXd reference = HessianByGeneralProducts(
          structure, actuation, positions, node_gradient, configuration, tangent);
      ASSERT_EQ(reused.rows(), tangent.reduced_dimension());
      ASSERT_EQ(reused.cols(), tangent.reduced_dimension());
      ASSERT_EQ(reference.rows(), tangent.reduced_dimension());
      for (int j = 0; j < reused.cols(); ++j) {
        for (int i = 0; i < reused.rows(); ++i) {
          ASSERT_EQ(reused(i, j), reference(i, j))
              << "trial " << trial << ", entry (" << i << ", " << j << ")";
        }
      }
    }
  }
  EXPECT_GT(centre_gauges, 0) << "no configuration exercised a centre-pinned gauge rod";
  EXPECT_GT(direction_gauges, 0) << "no configuration exercised identity centre frames only";
}

// The inertia-correcting LDLᵀ, dense and sparse: its count of negative pivots is the number of
// negative eigenvalues of H + shift I (Sylvester's law), and its solve is the inverse of a
// positive definite matrix, so −M⁻¹g is a descent direction; on a positive definite H it solves
// H y = g itself.
TEST(ReducedHessian, ModifiedLdltCountsTheInertiaAndGivesDescentSteps) {
  const Structure tower = PrismTower({.num_stages = 10, .num_struts = 4});
  const Eigen::VectorXd actuation = Eigen::VectorXd::Zero(tower.num_cables());
  const RodConfiguration configuration =
      RodConfigurationFromPositions(tower, tower.initial_positions());
  const Positions positions = NodePositions(tower, configuration);
  Positions node_gradient;
  EnergyAndNodeGradient(tower, actuation, positions, &node_gradient);
  const TangentSpace tangent(tower, configuration);
  const Eigen::VectorXd gradient = tangent.Reduce(tangent.PullBack(tower, node_gradient));
  const Eigen::MatrixXd dense =
      ReducedHessianDense(tower, actuation, positions, node_gradient, configuration, tangent);
  const Eigen::VectorXd eigenvalues = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(dense).eigenvalues();
  const double scale = dense.diagonal().cwiseAbs().maxCoeff();
  // The start of a 10-stage tower is indefinite (BENCHMARKS.md, growth_benchmark).
  const int negative = static_cast<int>((eigenvalues.array() < 0).count());
  ASSERT_GT(negative, 0) << "the start should be indefinite";
  for (bool sparse : {false, true}) {
    ReducedHessian hessian(sparse);
    hessian.Assemble(tower, actuation, positions, node_gradient, configuration, tangent);
    ASSERT_TRUE(hessian.FactorizeModifiedLdlt(0.0, 1e-8 * scale));
    EXPECT_EQ(hessian.NegativePivots(), negative) << (sparse ? "sparse" : "dense");
    const Eigen::VectorXd step = -hessian.Solve(gradient);
    EXPECT_LT(gradient.dot(step), 0) << (sparse ? "sparse" : "dense");
    // A shift beyond the most negative eigenvalue: positive definite, the plain solve.
    const double shift = -eigenvalues[0] + 0.1 * scale;
    ASSERT_TRUE(hessian.FactorizeModifiedLdlt(shift, 1e-8 * scale));
    EXPECT_EQ(hessian.NegativePivots(), 0);
    const Eigen::MatrixXd shifted =
        dense + shift * Eigen::MatrixXd::Identity(dense.rows(), dense.cols());
    const Eigen::VectorXd expected = shifted.ldlt().solve(gradient);
    EXPECT_LT((hessian.Solve(gradient) - expected).norm(), 1e-9 * expected.norm())
        << (sparse ? "sparse" : "dense");
  }
}

}  // namespace
}  // namespace tensegrity
