// Exact statics by Newton's method on the rod manifold (R³ × S²)^#rods: each rod is a centre and a
// unit direction, so rod lengths hold exactly; the potential energy
// E(x) = Σ_c [F^a_c l_c + k_c/2 max(l_c − l0_c, 0)²] is minimised with its exact gradient and
// Riemannian Hessian (docs/architecture.md, "Statics"), the six rigid motions removed by a gauge.
#pragma once

#include <string>

#include "formfind/equilibrium.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {

// How a Newton step is globalised (made to decrease E from far away).
enum class NewtonGlobalization {
  kAuto,                // the line search up to dense_max_dimension free coordinates, the trust
                        // region above (the line search is the original path: the small systems'
                        // results stay as they were)
  kLineSearch,          // damped Newton direction, step shortened to max_step, Armijo backtracking,
                        // linear retraction
  kTrustRegion,         // Levenberg–Marquardt trust region with a gain-ratio update of the
                        // damping and the corotational retraction (rod_coordinates.h)
  kInertiaCorrected,    // the same trust region on an inertia-correcting factorisation: one
                        // LDLᵀ of H + λ I per trial, negative pivots flipped (a descent step
                        // at any λ, the shift local to where H is indefinite), the gauge and so
                        // the sparse symbolic analysis kept from step to step
};
const char* ToString(NewtonGlobalization globalization);
// Throws std::invalid_argument for an unknown name ("auto", "line_search", "trust_region").
NewtonGlobalization NewtonGlobalizationFromString(const std::string& name);

// Whether a Newton solve starts where a dynamic-relaxation run to warm_start_residual stopped.
enum class NewtonWarmStart {
  kAuto,  // on structures above dense_max_dimension free coordinates (those the trust region
          // solves by default), where the warm start makes the solve faster; off below (the
          // six-strut ball: a few Newton steps cost less than the DR run; BENCHMARKS.md)
  kOff,   // never: Newton from the start itself
  kOn,    // always
};
const char* ToString(NewtonWarmStart warm_start);
// Throws std::invalid_argument for an unknown name ("auto", "off", "on").
NewtonWarmStart NewtonWarmStartFromString(const std::string& name);

// What the warm start runs.
enum class NewtonWarmStartMethod {
  kDynamicRelaxation,  // DR (stiffness masses, Barnes' back-step) to warm_start_residual
  kBlockGaussSeidel,   // symmetric sweeps of nonlinear block Gauss-Seidel with the unvisited
                       // blocks carried along (optim/block_gauss_seidel.h) to
                       // warm_start_residual or warm_start_max_sweeps
};
const char* ToString(NewtonWarmStartMethod method);
// Throws std::invalid_argument for an unknown name ("dynamic_relaxation", "block_gauss_seidel").
NewtonWarmStartMethod NewtonWarmStartMethodFromString(const std::string& name);

struct NewtonSolverOptions {
  // Converged when the largest residual nodal force after the rods' reactions (MaxResidualForce,
  // formfind/statics.h, the measure every solver uses) is at most this, N; > 0.
  double residual_tolerance = 1e-9;
  // Newton steps before giving up with kMaxIterations; >= 1.
  int max_iterations = 100;
  // Dense LDLᵀ / Cholesky, sparse CHOLMOD, or the automatic switch by size.
  LinearSolverType linear_solver = LinearSolverType::kAuto;
  // kAuto: dense up to this many free tangent coordinates (5 × #rods − 6), sparse above; >= 0.
  int dense_max_dimension = kDefaultDenseMaxDimension;
  // Line search or trust region (NewtonGlobalization).
  NewtonGlobalization globalization = NewtonGlobalization::kAuto;
  // Armijo sufficient-decrease constant of the backtracking line search on E, in (0, 0.5).
  double armijo = 1e-4;
  // Halvings of the step before the line search gives up; >= 1.
  int max_line_search_steps = 40;
  // Largest change per step of a rod's direction (rad) and of its centre (in units of its
  // length); longer Newton steps are shortened before the line search; > 0.
  double max_step = 0.5;
  // Levenberg–Marquardt damping for a Hessian that is not positive definite: the first shift
  // tried, relative to the largest |diagonal entry|; grown tenfold until Cholesky succeeds; > 0.
  double initial_damping = 1e-10;
  // Relative damping beyond which the step fails (kFailed); > initial_damping.
  double max_damping = 1e10;
  // Trust region: the damping λ (relative to the largest |diagonal entry| of H) of the first
  // step, (H + λ·scale I) δ = −g; then λ ← λ·max(1/3, 1 − (2ρ − 1)³) after a step with gain
  // ratio ρ = actual / predicted decrease of E > trust_region_min_gain_ratio (λ below 1e-12 is
  // dropped to 0: the pure Newton step), λ ← λ·ν, ν ← 2ν after a rejected one (Nielsen's update,
  // ν reset to 2 on success), ×4 while H + λ·scale I is not positive definite; > 0.
  double trust_region_initial_damping = 1e-3;
  // Trust region after a warm start: the first damping instead of trust_region_initial_damping
  // (relative, as that one). Near the equilibrium that DR left, H is mostly positive definite
  // and the undamped step good: starting at 1e-3 costs ~10 steps of damping decrease (496-1,000
  // members: 16-18 steps against 5-10, BENCHMARKS.md); > 0.
  double trust_region_warm_start_damping = 1e-12;
  // kInertiaCorrected: LDLᵀ pivots below this (relative to the largest |diagonal entry| of H)
  // in absolute value are raised to it; in (0, 1).
  double min_pivot = 1e-8;
  // Trust region: the smallest factor by which an accepted step lowers λ (the 1/3 of Nielsen's
  // update above); smaller lets λ fall faster after very good steps (after a warm start, 1/10:
  // BENCHMARKS.md); in (0, 1).
  double trust_region_damping_floor = 1.0 / 3.0;
  // Trust region: add the corotational retraction's second-order term to the model's Hessian
  // (CorotationalRetraction::SecondOrderTerm), so that the model is that of E along the path the
  // steps follow. Without it the model is the linear retraction's, and along the soft bending
  // modes of a tall tower its curvature is several times E's along the path (gain ratios ~1.85:
  // BENCHMARKS.md, branch newton-flat2); with it the gain ratios are ≈ 1 and, with
  // trust_region_damping_floor = 0.01, the 10,000-member tower takes 22 Newton steps instead of
  // 38. Off by default: the term's assembly (triplets, a new sparse pattern and symbolic analysis
  // every step) costs far more than the steps it saves.
  bool trust_region_corotational_model = false;
  // Trust region: the same corotational model H + G without assembling G. Each step solves
  // (H + G + λ·scale I) δ = −g by up to this many conjugate-gradient iterations preconditioned
  // by the Cholesky factor of H + λ·scale I (which the step factorises anyway; the first
  // iterate is then the plain step along it), G applied as an operator
  // (CorotationalRetraction::SecondOrderOperator), stopped at negative curvature (Steihaug) or
  // once the preconditioned residual has fallen to trust_region_cg_tolerance of its start; the
  // gain ratio is taken against that model. 0: off (the model H). Sparse trust region only;
  // ignored with trust_region_corotational_model. Off by default: it saves Newton steps on the
  // tall towers (10,000 members: 26 against 38) but the CG iterations cost more than the steps
  // saved (BENCHMARKS.md, branch newton-flat3); >= 0.
  int trust_region_cg_iterations = 0;
  // Relative preconditioned-residual tolerance of those iterations; in (0, 1).
  double trust_region_cg_tolerance = 0.1;
  // Smallest gain ratio at which a trust-region step is accepted; in [0, 0.25).
  double trust_region_min_gain_ratio = 1e-4;
  // Dynamic-relaxation warm start (formfind/dynamic_relaxation.h: stiffness masses, Barnes'
  // back-step, exact rod projection from the start) before Newton: where it applies (NewtonWarmStart).
  // Far from equilibrium a tall structure's reduced Hessian is indefinite in many places at
  // once, and the trust region's one damping, set by the worst of them, holds every step short
  // (BENCHMARKS.md, growth_benchmark); a few DR steps settle that.
  NewtonWarmStart warm_start = NewtonWarmStart::kAuto;
  // The warm start runs until the largest residual nodal force is at most this, N; then
  // Newton starts from where it stopped. 0: no warm start whatever warm_start says (the
  // option's former meaning); >= 0 and finite. 0.03 N rather than the former 0.1 N: on the
  // tallest towers the trust region after a looser warm start spends its steps on the soft
  // bending modes (10,000 members: 70 Newton steps after DR to 0.1 N, 38 after 0.03 N, for 20 %
  // less CPU; 2,008 members: 24 against 9; BENCHMARKS.md, branch newton-flat2).
  double warm_start_residual = 0.03;
  // Cap on the warm start's DR steps (reaching it is no failure: Newton starts from there); >= 1.
  int warm_start_max_iterations = 100000;
  // What the warm start runs (NewtonWarmStartMethod). kBlockGaussSeidel (the default): each
  // sweep costs O(#rods + #cables) and the sweeps needed do not grow with a tower's height (9 to
  // 0.03 N at every size; DR's steps grow like the height), so the 10,000-member tower takes
  // ~150 instead of ~500 ms CPU and the growth exponent is 1.24 instead of 1.55; a six-strut-per-
  // stage tower of 3,012 members 0.16 instead of 5.2 s. Each sweep costs ~185 DR steps, so on
  // towers of ~100-250 members it is slower by up to ~1 ms (112 members: ~0.9 against ~0.35 ms;
  // 3-strut stages of 1,506 members 15.6 against 12.6 ms). kDynamicRelaxation was the default
  // before (BENCHMARKS.md, branch newton-gs9 and session 9). The same tolerance
  // warm_start_residual ends either.
  NewtonWarmStartMethod warm_start_method = NewtonWarmStartMethod::kBlockGaussSeidel;
  // Cap on the block Gauss-Seidel warm start's symmetric sweeps (reaching it is no failure;
  // the sweeps are not cut by the solve's time limit, so this bounds them); >= 1.
  int warm_start_max_sweeps = 20;
  // Stability: kStable when every LDLᵀ pivot of the reduced Hessian at the solution exceeds this
  // times the largest |pivot| (positive definite, rigid motions removed); in [0, 1).
  double stability_tolerance = 1e-10;
  // Whether to classify stability at the solution (one extra factorisation).
  bool compute_stability = true;
  // Sparse path: keep the reduced Hessian's pattern, assembly slots and CHOLMOD symbolic
  // analysis in a workspace of the calling thread between solves, reused by the next solve on
  // that thread of a structure with the same rods and cables (node for node) while its gauge
  // is the same (the candidates of a search); the same numbers as without (the analysis
  // depends only on the pattern). false: a fresh workspace per solve.
  bool keep_symbolic_analysis = true;

  bool IsValid(std::string* why) const;
};

// Newton's method (registry name "newton") on the rod manifold. Line search: each step solves
// (H + μ I) δ = −g in the free tangent coordinates, μ = 0 when the reduced Hessian H is positive
// definite, shortens the step to max_step, backtracks (Armijo) and retracts c ← c + δc,
// u ← normalise(u + B ξ). Trust region: Levenberg–Marquardt steps (H + λ I) δ = −g, λ updated
// from the gain ratio, retracted by CorotationalRetraction, so that parts of a large structure
// may turn far in one step; the gauge is kept from step to step (one sparse symbolic analysis
// per solve). Inertia-corrected: the same trust region on LDLᵀ with flipped negative pivots.
// With a warm start (NewtonWarmStart) any of them starts where a DR run to warm_start_residual
// stopped; the result's message then names its DR steps.
// Slack cables contribute only their actuation term to H (E is C¹ there). Converges on the residual measure shared by every solver; reports stability from the
// reduced Hessian's inertia. Finds local minima of E (stable equilibria) from the given start.
// Const and thread-safe.
class NewtonSolver : public EquilibriumSolver {
 public:
  // Throws std::invalid_argument when the options are invalid.
  explicit NewtonSolver(const NewtonSolverOptions& options = {});

  std::string Name() const override { return "newton"; }
  const NewtonSolverOptions& options() const { return options_; }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override;

 private:
  NewtonSolverOptions options_;
};

// Stability of an equilibrium found by any solver: the inertia of the reduced Hessian (rigid
// motions removed) at `positions` (3 × #nodes; rod lengths taken from the structure), kStable when
// every LDLᵀ pivot exceeds `relative_tolerance` × the largest |pivot|. Meaningful only at an
// equilibrium. Throws std::invalid_argument for positions or actuation of the wrong shape.
Stability EquilibriumStability(const Structure& structure, const Eigen::VectorXd& actuation,
                               const Positions& positions, double relative_tolerance = 1e-10,
                               LinearSolverType linear_solver = LinearSolverType::kAuto,
                               int dense_max_dimension = kDefaultDenseMaxDimension);

}  // namespace tensegrity
