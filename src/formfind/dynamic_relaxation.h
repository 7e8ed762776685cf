// Form-finding by dynamic relaxation with kinetic damping (paper Sect. 2, eqs. (1)-(12)).
//
// Every node carries a fictitious mass and moves under the nodal force F_i = F^s_i + F^a_i + F^r_i
// (eq. (7): cable springs, actuation along the cables, the rod's constraint force), integrated by
// leapfrog (eqs. (3)-(5)). The kinetic energy (eq. (6)) is tracked; at each of its peaks every
// velocity is set to zero and the run restarts from the configuration at the peak. The run has
// converged when the largest residual nodal force after the rods' reactions (statics.h,
// ResidualForces) is below a tolerance, the same measure every EquilibriumSolver uses.
#pragma once

#include <string>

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

// Parameters of dynamic relaxation; defaults are Table 1 of the paper where it gives one.
struct DynamicRelaxationOptions {
  // Δt, s, > 0 and finite (Table 1: 0.001). Table 1's value is very conservative: on the
  // six-strut ball under random forces Δt = 0.02 s (m = 1) reaches the same equilibria in ~65
  // iterations instead of ~890 (bench/dr_benchmark.cc); Δt = 0.1 s diverges.
  double time_step = 0.001;
  // m_i, the fictitious mass of every node, kg, > 0 and finite (Table 1: 1). Only Δt²/m matters
  // for the path to the equilibrium.
  double nodal_mass = 1.0;
  // Convergence when the largest residual nodal force (after the rods' reactions; statics.h,
  // ResidualForces, the measure of every solver) is below this, N, > 0 and finite. 1e-4 N is
  // ~5e-6 of a typical cable tension (10-50 N). Measured on the six-strut ball under 50 random
  // force vectors in [0, 45] N, nodes end within 4e-7 m and scores within 3e-7 m of a 1e-9 N
  // reference (the error scales with the tolerance, ~3.5e-3 m/N), far below the paper's best
  // score of −0.0079 m, at a median of ~890 iterations (1e-3 N: ~760, 1e-6 N: ~1,190).
  // Tighten it for finite differences through the solver.
  double force_tolerance = 1e-4;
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

  // True when every field is in range; otherwise false and, if `why` is not null, a message
  // naming the field, its value and the rule ("time_step = -1 s; must be finite and > 0").
  bool IsValid(std::string* why) const;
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

}  // namespace tensegrity
