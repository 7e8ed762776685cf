// Rods as centre + unit direction: the configuration manifold (R³ × S²)^#rods on which the Newton
// solver, the Ceres solver and the implicit gradients work, with the exact gradient and Riemannian
// Hessian of the potential energy E(x) = Σ_c [F^a_c l_c + k_c/2 max(l_c − l0_c, 0)²]
// (docs/architecture.md, "Statics"), and a gauge that removes the six rigid-body motions.
//
// Rod r has centre c_r and unit direction u_r (from node_a to node_b); its nodes are
// x_a = c_r − h_r u_r and x_b = c_r + h_r u_r with h_r = R0_r / 2, so every rod keeps its length
// exactly. Tangent coordinates: rod r owns the five coordinates 5r .. 5r+4, three for its centre
// (in an orthonormal frame C_r, the identity except for the gauge rod below) and two for its
// direction (in an orthonormal basis B_r of the tangent plane at u_r).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "formfind/equilibrium.h"
#include "formfind/structure.h"

namespace tensegrity {

// The rods' configuration, one column per rod.
struct RodConfiguration {
  Eigen::Matrix3Xd centers;     // c_r, 3 × #rods, m
  Eigen::Matrix3Xd directions;  // u_r, 3 × #rods, unit vectors from node_a to node_b
};

// The configuration of `positions` (3 × #nodes): rod midpoints and normalised directions. The
// rods' current lengths are ignored (NodePositions puts the nodes back at R0_r apart).
RodConfiguration RodConfigurationFromPositions(const Structure& structure,
                                               const Positions& positions);

// Node positions (3 × #nodes) of a rod configuration: c_r ∓ (R0_r / 2) u_r.
Positions NodePositions(const Structure& structure, const RodConfiguration& configuration);
void NodePositions(const Structure& structure, const RodConfiguration& configuration,
                   Positions* positions);

// An orthonormal basis (3 × 2) of the plane perpendicular to the unit vector u.
Eigen::Matrix<double, 3, 2> TangentBasis(const Eigen::Vector3d& u);

// The tangent space of the rod manifold at one configuration, with the gauge: six tangent
// coordinates are pinned (held at zero) so that the rigid motions, a 6-dimensional null space of
// the energy, are removed. Pinned: the centre (3) and direction (2) of rod 0, and one coordinate
// that stops the spin about rod 0's axis: of all rods' centre and direction coordinates, the one
// that spin moves most (a centre along u_0 × (c_r − c_0), or a direction along u_0 × u_r). The
// pinned values' 6 × 6 block of the rigid-motion generators is then non-singular, so the free
// coordinates are a complement of the rigid motions. When the spin moves no other rod (a single
// rod, or all rods on one line) only 5 coordinates are pinned.
class TangentSpace {
 public:
  TangentSpace(const Structure& structure, const RodConfiguration& configuration);
  // The same, but keeping the spin-pinned coordinate of `previous` (a tangent space of the same
  // structure at an earlier configuration) while the spin still moves it at least half as much
  // as the coordinate it moves most: the reduced pattern, and with it a sparse factorisation's
  // symbolic analysis, then stays the same from one Newton step to the next.
  TangentSpace(const Structure& structure, const RodConfiguration& configuration,
               const TangentSpace& previous);

  int num_rods() const { return static_cast<int>(direction_bases_.size()); }
  // 5 × #rods.
  int dimension() const { return 5 * num_rods(); }
  // Free (unpinned) coordinates: dimension() − 6.
  int reduced_dimension() const { return reduced_dimension_; }
  // For each tangent coordinate its index among the free ones, or −1 when pinned.
  const std::vector<int>& reduced_index() const { return reduced_index_; }

  // The orthonormal frame of rod r's centre coordinates (3 × 3) and the basis B_r (3 × 2).
  const Eigen::Matrix3d& center_frame(int rod) const { return center_frames_[rod]; }
  const Eigen::Matrix<double, 3, 2>& direction_basis(int rod) const { return direction_bases_[rod]; }

  // ∂x_node / ∂(its rod's 5 tangent coordinates): [C_r, ±h_r B_r], 3 × 5.
  Eigen::Matrix<double, 3, 5> NodeJacobian(const Structure& structure, int node) const;

  // Retraction: c_r += C_r δc_r, u_r ← normalise(u_r + B_r ξ_r). `step` has dimension() entries.
  RodConfiguration Retract(const RodConfiguration& configuration,
                           const Eigen::VectorXd& step) const;

  // The tangent-coordinate gradient (dimension()) of a function of the node positions from its
  // node gradient (3 × #nodes): Σ over a rod's nodes of NodeJacobianᵀ ∂φ/∂x.
  Eigen::VectorXd PullBack(const Structure& structure, const Positions& node_gradient) const;
  // Reduce(PullBack(structure, node_gradient)) into `reduced` (the same values; no temporary,
  // and no allocation when `reduced` already has reduced_dimension() entries).
  void PullBackReduced(const Structure& structure, const Positions& node_gradient,
                       Eigen::VectorXd* reduced) const;

  // This tangent space rebuilt at `configuration` (as if constructed there without `previous`),
  // reusing its storage.
  void Rebuild(const Structure& structure, const RodConfiguration& configuration);

  // The six (or five) infinitesimal rigid motions in tangent coordinates, one per column
  // (dimension() × 6): translations along x, y, z, then rotations about x, y, z through c_0.
  Eigen::MatrixXd RigidMotions(const Structure& structure,
                               const RodConfiguration& configuration) const;

  // Keeps only the free coordinates of a full tangent vector, and the inverse (zeros when pinned).
  Eigen::VectorXd Reduce(const Eigen::VectorXd& full) const;
  Eigen::VectorXd Expand(const Eigen::VectorXd& reduced) const;
  // Expand into `full` (no allocation when it already has dimension() entries).
  void Expand(const Eigen::VectorXd& reduced, Eigen::VectorXd* full) const;

 private:
  std::vector<Eigen::Matrix3d> center_frames_;
  std::vector<Eigen::Matrix<double, 3, 2>> direction_bases_;
  std::vector<int> reduced_index_;
  int reduced_dimension_ = 0;
  int gauge_rod_ = -1;         // the rod whose coordinate stops the spin, −1 when none
  bool pin_direction_ = false;  // whether that coordinate is a direction (else a centre) one

  void Build(const Structure& structure, const RodConfiguration& configuration,
             const TangentSpace* previous);
};

// A retraction that follows large rigid rotations of parts of a structure: the linear
// retraction (TangentSpace::Retract) moves every centre along a straight line, so a part that
// turns by an angle φ about a distant axis is stretched by O(φ²) and a step may turn it only a
// little; on a tall tower, whose stages turn progressively, the steps needed then grow with its
// height. Here each rod r gets the rotation ω_r that best fits (least squares) the linear
// displacements of its two nodes and of the nodes joined to them by cables; centres are placed
// along a breadth-first spanning tree of the rods (rods adjacent when a cable joins them, each
// connected component rooted at its lowest-numbered rod, whose centre moves linearly): a child's
// offset d from its parent becomes R(ω̄) d + (δd − ω̄ × d), ω̄ the mean of the two rotations,
// and a direction u becomes normalise(R(ω_r) u + (δu − ω_r × u)). To first order this is the
// linear retraction (so Newton's local convergence is unchanged), and a rigid rotation of a
// part is followed exactly. Immutable after construction; thread-safe.
class CorotationalRetraction {
 public:
  explicit CorotationalRetraction(const Structure& structure);

  // The configuration reached from `configuration` (node positions `positions`, 3 × #nodes) by
  // the tangent step `step` (tangent.dimension() entries, in tangent's coordinates).
  RodConfiguration Retract(const Structure& structure, const TangentSpace& tangent,
                           const RodConfiguration& configuration, const Positions& positions,
                           const Eigen::VectorXd& step) const;

  // The second-order term this retraction adds to the energy's model beyond the linear
  // retraction's (whose model is the reduced Hessian): the symmetric matrix G in the free
  // coordinates of `tangent` with d²/dt² E(Retract(t δ)) at t = 0 equal to δᵀ (H + G) δ.
  // Per tree edge p → q with offset d = c_q − c_p and S the summed centre force ∂E/∂c of q's
  // subtree: ω̄ᵀ (½ (d Sᵀ + S dᵀ) − (d · S) I) ω̄, ω̄ the edge's mean fitted rotation (linear in
  // δ); per rod: (ω · u)(ω · P_u ∂E/∂u). It vanishes at an equilibrium (S = 0, P_u ∂E/∂u = 0)
  // and couples rods up to three cable hops apart. `node_gradient` is ∂E/∂x at `positions`.
  Eigen::SparseMatrix<double> SecondOrderTerm(const Structure& structure, const TangentSpace& tangent,
                                              const RodConfiguration& configuration,
                                              const Positions& positions,
                                              const Positions& node_gradient) const;

  // The same G as an operator: products G v without assembling G (which couples rods three
  // cable hops apart: 3.6× the reduced Hessian's non-zeros on the towers). Built in
  // O(#rods + #cables); one product costs about as much as one Retract.
  class SecondOrderOperator {
   public:
    // G v for v in the free coordinates of the tangent space it was made for.
    Eigen::VectorXd Apply(const Eigen::VectorXd& v) const;

   private:
    friend class CorotationalRetraction;
    std::vector<int> reduced_index_;
    // ω_r = Σ_k blocks_[k] δ_{rods_[k]}, k in [rod_begin_[r], rod_begin_[r + 1]).
    std::vector<int> rod_begin_, rods_;
    std::vector<Eigen::Matrix<double, 3, 5>> blocks_;
    std::vector<int> parent_;
    std::vector<Eigen::Matrix3d> edge_;  // per rod with a parent: the tree edge's 3 × 3 form
    std::vector<Eigen::Matrix3d> rod_;   // per rod: its direction term's 3 × 3 form
  };
  SecondOrderOperator SecondOrderOperatorAt(const Structure& structure, const TangentSpace& tangent,
                                            const RodConfiguration& configuration,
                                            const Positions& positions,
                                            const Positions& node_gradient) const;

 private:
  // W_r (SecondOrderTerm): ω_r = Σ_k (*blocks)[r][k] δ_{(*rods)[r][k]} (3 × 5 blocks).
  void RotationMaps(const Structure& structure, const TangentSpace& tangent,
                    const Positions& positions, std::vector<std::vector<int>>* rods,
                    std::vector<std::vector<Eigen::Matrix<double, 3, 5>>>* blocks) const;
  // Per rod: the summed centre force ∂E/∂c of its subtree.
  Eigen::Matrix3Xd SubtreeForces(const Structure& structure, const Positions& node_gradient) const;

  std::vector<int> order_;                    // rods in breadth-first order, roots first in each tree
  std::vector<int> parent_;                   // parent rod in the tree, −1 for a root
  std::vector<std::vector<int>> fit_nodes_;   // per rod: its nodes and their cable neighbours
};

// Potential energy (J) and its node gradient ∂E/∂x (3 × #nodes, N; minus the cable forces).
// Cables whose ends coincide contribute their energy and no force.
double EnergyAndNodeGradient(const Structure& structure, const Eigen::VectorXd& actuation,
                             const Positions& positions, Positions* node_gradient);

// The largest residual nodal force after the rods' reactions (the measure of MaxResidualForce in
// formfind/statics.h), from the node gradient and the rod directions.
double MaxResidualFromNodeGradient(const Structure& structure,
                                   const RodConfiguration& configuration,
                                   const Positions& node_gradient);

// The Riemannian Hessian of E in tangent coordinates restricted to the free coordinates:
// Σ_c J_cᵀ K_c J_c over cables (K_c = t'_c n nᵀ + t_c/l_c (I − n nᵀ), t'_c = k_c on the taut
// branch and 0 on the slack one, where E is only C¹) plus, per rod, the curvature term of the
// sphere constraint −(u_r · ∂E/∂u_r) I₂ on its direction block. `node_gradient` is ∂E/∂x at
// `positions`. Dense: reduced_dimension() square. Sparse: the same matrix, lower and upper
// triangles, with every cable's blocks present (zeros included) so that the pattern depends only
// on the structure.
Eigen::MatrixXd ReducedHessianDense(const Structure& structure, const Eigen::VectorXd& actuation,
                                    const Positions& positions, const Positions& node_gradient,
                                    const RodConfiguration& configuration,
                                    const TangentSpace& tangent);
// ReducedHessianDense into `hessian` (the same bits; no allocation when it already has the
// reduced size, none for scratch either after the first call on a thread).
void ReducedHessianDenseInto(const Structure& structure, const Eigen::VectorXd& actuation,
                             const Positions& positions, const Positions& node_gradient,
                             const RodConfiguration& configuration, const TangentSpace& tangent,
                             Eigen::MatrixXd* hessian);
// The same Riemannian Hessian in all dimension() tangent coordinates (no gauge), dense. With
// `node_gradient` the node gradient of a Lagrangian E + (terms linear in x: gravity, ground
// constraints times their multipliers) it is that Lagrangian's Hessian (the linear terms enter
// only through the sphere-curvature term); optim/grounded_statics.h uses it so.
Eigen::MatrixXd FullHessianDense(const Structure& structure, const Eigen::VectorXd& actuation,
                                 const Positions& positions, const Positions& node_gradient,
                                 const RodConfiguration& configuration, const TangentSpace& tangent);
Eigen::SparseMatrix<double> ReducedHessianSparse(const Structure& structure,
                                                 const Eigen::VectorXd& actuation,
                                                 const Positions& positions,
                                                 const Positions& node_gradient,
                                                 const RodConfiguration& configuration,
                                                 const TangentSpace& tangent);

// How the reduced Newton / KKT systems are solved.
enum class LinearSolverType {
  kAuto,    // dense up to a size threshold, sparse above it
  kDense,   // Eigen dense Cholesky / LDLT
  kSparse,  // sparse: CHOLMOD (SuiteSparse, via Eigen's CholmodSupport) for Cholesky, Eigen's
            // SimplicialLDLT for LDLᵀ
};
const char* ToString(LinearSolverType type);
// Throws std::invalid_argument for an unknown name ("auto", "dense", "sparse").
LinearSolverType LinearSolverTypeFromString(const std::string& name);

// The default size switch of kAuto: dense up to this many free tangent coordinates (the six-strut
// ball has 24, a 12-strut prism 54), sparse above; bench/equilibrium_benchmark.cc measures the
// crossover.
inline constexpr int kDefaultDenseMaxDimension = 60;

// Whether `type` means the sparse path for a reduced system of `dimension` unknowns: kAuto picks
// sparse above `dense_max_dimension`.
bool UseSparse(LinearSolverType type, int dense_max_dimension, int dimension);

// The reduced Hessian, dense or sparse, with its factorisations: Cholesky of H + shift I for
// damped Newton steps, and LDLᵀ of H for inertia (stability) and for solves with an indefinite
// but non-singular H (sensitivities at an unstable equilibrium). Factorising is not
// thread-safe; make one per solve. Solve() may be called concurrently after FactorizeLdlt()
// (not after a sparse FactorizeCholesky(): CHOLMOD's solve uses shared workspace).
class ReducedHessian {
 public:
  explicit ReducedHessian(bool sparse);
  ~ReducedHessian();
  ReducedHessian(const ReducedHessian&) = delete;
  ReducedHessian& operator=(const ReducedHessian&) = delete;

  bool sparse() const { return sparse_; }
  int dimension() const;

  // Assembles the matrix of ReducedHessianDense / ReducedHessianSparse; drops any factorisation.
  // Sparse: the first assembly for a gauge (TangentSpace::reduced_index) builds the pattern and
  // the value slot of every entry; later ones add in place into the same pattern (the same sums
  // in the same order), and the CHOLMOD symbolic analysis is kept until the gauge changes.
  void Assemble(const Structure& structure, const Eigen::VectorXd& actuation,
                const Positions& positions, const Positions& node_gradient,
                const RodConfiguration& configuration, const TangentSpace& tangent);

  // Adds a symmetric matrix of dimension() (both triangles) to the assembled one; drops any
  // factorisation. Sparse: the sum's pattern replaces the fixed one, so the next Assemble and
  // factorisation rebuild the pattern and the symbolic analysis. Throws std::invalid_argument
  // for a wrong size.
  void AddMatrix(const Eigen::SparseMatrix<double>& matrix);
  // Largest absolute diagonal entry (the scale for damping and pivot tolerances); 0 when empty.
  double MaxAbsDiagonal() const;

  // Cholesky factorisation of H + shift I; false when that matrix is not (numerically) positive
  // definite.
  bool FactorizeCholesky(double shift);
  // LDLᵀ factorisation of H (symmetric pivoting when dense); false when it breaks down. The pivots
  // D then give H's inertia (Sylvester's law).
  bool FactorizeLdlt();
  // Inertia-correcting factorisation for Newton steps on an indefinite H: LDLᵀ of H + shift I
  // (dense: symmetric pivoting; sparse: fill-reducing ordering, its symbolic analysis kept for
  // as long as the pattern), then every pivot d replaced by max(|d|, min_pivot), so that Solve()
  // applies the inverse of the positive definite M = L |D| Lᵀ (H + shift I itself where that is
  // positive definite with pivots above min_pivot). false when the factorisation breaks down
  // (a zero pivot) or gives non-finite factors. shift >= 0, min_pivot > 0.
  bool FactorizeModifiedLdlt(double shift, double min_pivot);
  // After FactorizeModifiedLdlt: how many pivots of H + shift I were negative (its inertia).
  int NegativePivots() const;
  // The LDLᵀ pivots D (after FactorizeLdlt).
  Eigen::VectorXd LdltPivots() const;

  // Solves with the last factorisation: (H + shift I) y = rhs, or H y = rhs after LDLᵀ.
  Eigen::VectorXd Solve(const Eigen::VectorXd& rhs) const;
  Eigen::MatrixXd Solve(const Eigen::MatrixXd& rhs) const;

  const Eigen::MatrixXd& dense_matrix() const { return dense_; }
  const Eigen::SparseMatrix<double>& sparse_matrix() const { return sparse_matrix_; }

 private:
  struct Factors;
  bool sparse_;
  Eigen::MatrixXd dense_;
  Eigen::SparseMatrix<double> sparse_matrix_;
  std::unique_ptr<Factors> factors_;
};

// Stability from the LDLᵀ pivots of the reduced Hessian (rigid motions removed by the gauge):
// kStable when every pivot exceeds `relative_tolerance` × the largest absolute pivot, else
// kUnstable (a negative pivot: a saddle; a vanishing one: a mechanism with no stiffness).
// kNotComputed for an empty pivot vector.
Stability StabilityFromPivots(const Eigen::VectorXd& pivots, double relative_tolerance);

}  // namespace tensegrity
