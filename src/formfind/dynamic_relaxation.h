// Form-finding by dynamic relaxation with kinetic damping (paper Sect. 2, eqs. (1)-(12)).
//
// Every node carries a fictitious mass and moves under the nodal force F_i = F^s_i + F^a_i + F^r_i
// (eq. (7): cable springs, actuation along the cables, the rod's constraint force), integrated by
// leapfrog (eqs. (3)-(5)). The kinetic energy (eq. (6)) is tracked; at each of its peaks every
// velocity is set to zero and the run restarts from the configuration at the peak. The run has
// converged when the largest residual nodal force after the rods' reactions (statics.h,
// ResidualForces) is below a tolerance, the same measure every EquilibriumSolver uses.
// The fictitious masses are the paper's (one for all nodes, Table 1) or Barnes' from the
// stiffness (MassScheme::kStiffness: ~17× fewer iterations on the six-strut ball).
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "formfind/equilibrium.h"

namespace tensegrity {

// How the rods keep their lengths.
enum class RodConstraint {
  // Each step the rod's axial reaction balances its two ends (statics.h, RodCompressions), and
  // after each position update the two end nodes are moved symmetrically about the rod's midpoint
  // onto the rod length and their relative axial velocity is removed (SHAKE/RATTLE style). The
  // rod-length error stays at rounding level.
  kProjection,
  // The paper's constraint force, eqs. (11)-(12), and nothing else: the rod length is held at
  // the acceleration level only and drifts a little (the paper reports 0.14 % at worst; this
  // implementation 0.018 % on the six-strut ball under random forces in [0, 45] N, 0.11 % on an
  // 8-strut prism).
  // Interpretation: eq. (12) is the radial component of Newton's law for node k, written with
  // node k = node i + R0 e_R(φ, θ). a_i is node i's acceleration at the same time t, which
  // eqs. (1)-(2) give as F_i(t)/m_i, the rod force −F^r_ik e_R included; so eq. (12) is linear in
  // F^r_ik and is solved in closed form. For equal nodal masses m:
  //   F^r_ik = ((F_i − F_k)·e_R)/2 − (m/2)·|v_⊥|²/R0,
  // with F = F^s + F^a, e_R the unit vector from node i to node k, and
  // R0(φ'² + θ'² sin²φ) = |v_⊥|²/R0, v_⊥ the part of v_k − v_i perpendicular to the rod, taken at
  // the latest half step (t − Δt/2) since leapfrog has no velocity at t. The first term is the
  // rod's static reaction (statics.h, RodCompressions); the second is the centripetal force of
  // the ends' relative rotation. (Reading a_i instead as the previous step's acceleration, an
  // explicit lag, lets the rods drift by up to 0.86 % on the same forces.)
  kPaper,
};
const char* ToString(RodConstraint rod_constraint);  // "projection", "paper"
// Throws std::invalid_argument for an unknown name.
RodConstraint RodConstraintFromString(const std::string& name);

// How the fictitious nodal masses are chosen. They shape the path to the equilibrium, never the
// equilibrium itself: the run stops on the residual force, which does not involve them.
enum class MassScheme {
  // Every node has nodal_mass, with the fixed time_step (the paper, Table 1).
  kUniform,
  // Barnes' fictitious masses from the stiffness, recomputed at every kinetic-energy restart
  // (the velocities are then zero, so nothing else changes): m_i = λ (Δt²/2) S_i, λ =
  // mass_safety_factor, S_i = Σ over the cables at node i of (k_c + T_c/l_c) (axial plus
  // geometric stiffness; k_c is counted even while the cable is slack, since it may become taut
  // before the next restart) plus |C_r|/R0_r for node i's rod (the rod's geometric stiffness,
  // C_r its compression; rods are constraints, not springs).
  // Stability: leapfrog on the linearisation x'' = −M⁻¹K x is stable when Δt² λ_max(M⁻¹K) < 4.
  // A cable's 3×3 stiffness block k e eᵀ + (T/l)(I − e eᵀ) has norm max(k, T/l) <= k + T/l and
  // stands at +block on the diagonal and −block off it, so block Gershgorin bounds λ_max(M⁻¹K)
  // by max_i 2 S_i/m_i (the rod's term likewise, with norm |C|/R0; the motion on the rod-length
  // constraints, with the mass-weighted projection below, has eigenvalues below the
  // unconstrained ones, and a compressed rod only softens it). Hence Δt² < 2 m_i/S_i at every
  // node, which m_i = λ (Δt²/2) S_i meets with λ >= 1 (tests/formfind check it against finite
  // differences). Δt and nodal_mass then do not matter: only Δt²/m_i enters the path (Δt is
  // kept as given and the masses scale with it, so velocities and energies keep their units).
  // The two ends of a rod now differ in mass, so the rod constraint keeps the rod's centre of
  // mass: the axial reaction in the velocity update is the one that gives both ends the same
  // axial acceleration, C = (m_b F_a·e − m_a F_b·e)/(m_a + m_b), the projection moves a by
  // m_b/(m_a + m_b) of the correction and b by m_a/(m_a + m_b), and the relative axial velocity
  // is removed keeping the momentum. The residual that decides convergence is still
  // ResidualForces' (statics.h), as for kUniform. Needs RodConstraint::kProjection: with the
  // paper's rod force (held at the acceleration level only) the rods drift by 0.3-2.9 % at these
  // steps, measured on the ball, prisms and NTRT models, against the paper's 0.14 %.
  // A node without stiffness (every cable at it without stiffness or tension, its rod unloaded)
  // gets the floor 1e-6 × the largest mass, so no mass is 0 or NaN.
  // Safeguard: kinetic damping only removes energy, so the potential energy (statics.h,
  // PotentialEnergy) falls from restart to restart; if it rises by more than 1e-12 relative (a
  // cycle through a stiff cable's slack/taut kink, seen without back-step at λ = 1.2, which
  // then never converged), every later mass is doubled; the message then says so. No run on the
  // six-strut ball, the prisms or the NTRT models needed it.
  // Measured on the six-strut ball under random forces in [0, 45] N (tolerance 1e-4 N), with
  // back_step: median 51 iterations against 888 for the paper's Δt and m (17×);
  // bench/dr_benchmark.cc.
  kStiffness,
  // An adaptive time step instead: every node gets the same mass, and at every restart the time
  // step becomes the stability bound above over all nodes, Δt_eff² = 2 m/(λ max_i S_i) (done as
  // equal masses λ (Δt²/2) max_i S_i: the same path, since only Δt²/m enters). The same
  // iteration counts as kStiffness where the stiffness is alike everywhere (the ball, prisms,
  // NTRT models); where it is not (4 cables 45 times stiffer than the rest) kStiffness needs
  // about half as many.
  kAdaptiveTimeStep,
};
const char* ToString(MassScheme mass_scheme);  // "uniform", "stiffness", "adaptive-time-step"
// Throws std::invalid_argument for an unknown name, listing the valid ones.
MassScheme MassSchemeFromString(const std::string& name);

// Parameters of dynamic relaxation; defaults are Table 1 of the paper where it gives one.
struct DynamicRelaxationOptions {
  // Δt, s, > 0 and finite (Table 1: 0.001). Table 1's value is very conservative: on the
  // six-strut ball under random forces Δt = 0.02 s (m = 1) reaches the same equilibria in ~65
  // iterations instead of ~890 (bench/dr_benchmark.cc); Δt = 0.1 s diverges. MassScheme::
  // kStiffness chooses Δt²/m per node from the stiffness instead (~51 iterations with back-step).
  double time_step = 0.001;
  // m_i, the fictitious mass of every node, kg, > 0 and finite (Table 1: 1). Only Δt²/m matters
  // for the path to the equilibrium. Used by MassScheme::kUniform only (the others fall back to it
  // where no node has any stiffness).
  double nodal_mass = 1.0;
  // Convergence when the largest residual nodal force (after the rods' reactions; statics.h,
  // ResidualForces, the measure of every solver; the same name as NewtonSolverOptions' and
  // CeresSolverOptions') is below this, N, > 0 and finite. 1e-4 N is ~5e-6 of a typical cable
  // tension (10-50 N). Measured on the six-strut ball under 50 random
  // force vectors in [0, 45] N, nodes end within 4e-7 m and scores within 3e-7 m of a 1e-9 N
  // reference (the error scales with the tolerance, ~3.5e-3 m/N), far below the paper's best
  // score of −0.0079 m, at a median of ~890 iterations (1e-3 N: ~760, 1e-6 N: ~1,190).
  // Tighten it for finite differences through the solver.
  double residual_tolerance = 1e-4;
  // Cap on iterations, >= 1; reaching it reports kMaxIterations (and the latest positions). A
  // six-strut ball equilibrium under forces in [0, 45] N takes 730-1,120 with the defaults (500
  // random force vectors; median 882).
  int max_iterations = 100000;
  // Barnes' back-step: at a kinetic-energy peak restart from the configuration at the vertex of
  // the parabola through the last three kinetic energies, instead of from the latest
  // configuration (the paper). Off by default, as in the paper: measured on the six-strut ball
  // under random forces it lowers the median iteration count by about 1.5 % (882 -> 870) and the
  // 95th percentile by 5 % (500 force vectors; bench/dr_benchmark.cc), and the equilibria are
  // the same: too little to depart from the paper by default.
  bool back_step = false;
  // How the rods keep their lengths (see RodConstraint).
  RodConstraint rod_constraint = RodConstraint::kProjection;
  // How the nodal masses are chosen (see MassScheme). kUniform is the paper.
  MassScheme mass_scheme = MassScheme::kUniform;
  // λ of kStiffness and kAdaptiveTimeStep, finite and >= 1 (1: the Gershgorin bound itself);
  // unused by kUniform. 1.3 is tuned for back_step = true (1.1-1.5 do about as well; closer to 1
  // the stiffest mode rings near the step's limit and trips the kinetic-energy peaks early).
  // Without back-step 2 does better (six-strut ball: 69 iterations against 86 at 1.3).
  double mass_safety_factor = 1.3;

  // True when every field is in range; otherwise false and, if `why` is not null, a message
  // naming the field, its value and the rule ("time_step = -1 s; must be finite and > 0").
  bool IsValid(std::string* why) const;
  bool operator==(const DynamicRelaxationOptions&) const = default;
};

// Dynamic relaxation with kinetic damping. Works for any structure of isolated rods. Holds no
// mutable state: one instance may serve many threads. Solve() (equilibrium.h) fills the result's
// termination, message, positions, iterations, energy_peaks, the worst rod-length error over the
// run (max_rod_length_error_during_run) and, when asked, the trace (paper Fig. 2).
//
// One iteration is one force evaluation and velocity update: a leapfrog step (eqs. (3)/(5), (4))
// or, when the kinetic energy fell, a detected peak: the step is discarded, every velocity is
// set to zero (counted in energy_peaks) and the next iteration restarts with the half step of
// eq. (5) from the latest configuration (or the back-stepped one). The run stops before a step
// whose starting configuration already meets the force tolerance; the result's positions are
// that configuration. kDiverged (a non-finite force or kinetic energy, e.g. Δt too large)
// returns the start positions.
// Trace, one entry per iteration: force_sum[k] = Σ_i |F_i| (eq. (7), the rods' forces included)
// at the configuration iteration k started from; kinetic_energy[k] = eq. (6) after iteration k
// (0 at a peak, where the velocities were zeroed); peaks = the iterations that detected a peak.
class DynamicRelaxation : public EquilibriumSolver {
 public:
  // Throws std::invalid_argument with IsValid's message when the options are invalid.
  explicit DynamicRelaxation(const DynamicRelaxationOptions& options = {});

  const DynamicRelaxationOptions& options() const { return options_; }
  std::string Name() const override { return "dr"; }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override;

 private:
  DynamicRelaxationOptions options_;
};

// Dynamic relaxation of many actuations of one structure, relaxed together up front: the
// constructor solves every actuation from the structure's initial positions (projected onto the
// rods, as Solve() does) with the batch kernel, which relaxes several equilibria at once, one
// per SIMD lane (4 with AVX2, 8 with AVX-512F, 2 with SSE2; RodConstraint::kProjection with
// MassScheme::kUniform, back-step or not; other options are relaxed one at a time), spread over
// `threads` threads. Solve() then returns for each of those actuations exactly what
// DynamicRelaxation(options).Solve() gives for it, bit for bit and whatever the thread count
// (every field but wall_time_s, which is that call's own time: the batch's time is
// batch_wall_time_s()); for anything else (another structure object, a start other than the
// initial positions, another actuation, a trace) it solves as DynamicRelaxation does. The batch
// ignores time limits (Solve()'s time_limit_s applies to the solves it does itself only).
// Holds no mutable state after construction: one instance may serve many threads.
class DynamicRelaxationBatch : public DynamicRelaxation {
 public:
  // `actuations`: one force per cable each, N (ValidateActuation, statics.h). Throws
  // std::invalid_argument for invalid options, a null structure, an invalid actuation (naming
  // its index) or threads < 1.
  DynamicRelaxationBatch(const DynamicRelaxationOptions& options,
                         std::shared_ptr<const Structure> structure,
                         const std::vector<Eigen::VectorXd>& actuations, int threads = 1);

  // Wall time of relaxing the batch in the constructor, s.
  double batch_wall_time_s() const { return batch_wall_time_s_; }

 protected:
  EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                            const Positions& start, const SolveControl& control) const override;

 private:
  // The relaxed result for `actuation` (bit-equal) on `structure` (the same object), or null.
  const EquilibriumResult* Find(const Structure& structure,
                                const Eigen::VectorXd& actuation) const;

  std::shared_ptr<const Structure> structure_;
  Positions start_;                             // the projected initial positions
  std::vector<Eigen::VectorXd> actuations_;     // as given
  std::vector<EquilibriumResult> results_;      // DoSolve's result for each
  std::unordered_multimap<std::size_t, std::size_t> index_;  // hash of the bits -> index
  double batch_wall_time_s_ = 0;
};

// The fictitious nodal masses (kg, one per node) that dynamic relaxation with `options` gives
// the nodes at a kinetic-energy restart at `positions` (3 × #nodes, m) under `actuation` (N, one
// per cable): nodal_mass for every node with MassScheme::kUniform; with kStiffness and
// kAdaptiveTimeStep the masses of MassScheme (m_i = λ (Δt²/2) S_i, floored at 1e-6 × the
// largest; for kAdaptiveTimeStep all the largest), from the same code as the solver, before any
// raise by the solver's safeguard. The rod axes are taken as they are at `positions`.
// Throws std::invalid_argument for invalid options, an actuation vector of the wrong size or not
// finite, or positions of the wrong shape or not finite.
Eigen::VectorXd FictitiousNodalMasses(const Structure& structure, const Positions& positions,
                                      const Eigen::VectorXd& actuation,
                                      const DynamicRelaxationOptions& options);

}  // namespace tensegrity
