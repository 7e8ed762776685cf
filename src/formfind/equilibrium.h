// One interface for every equilibrium solver (dynamic relaxation here; Newton and Ceres in
// src/optim). Drake's SolverInterface pattern: the non-virtual Solve() validates input, times the
// run and fills the shared fields of the result; DoSolve() does the solver's own work.
#pragma once

#include <chrono>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity {

// Why a solve stopped.
enum class EquilibriumTermination {
  kConverged,      // largest residual nodal force below the tolerance
  kMaxIterations,  // iteration cap reached first: not an equilibrium
  kDiverged,       // a non-finite value appeared, or the geometry degenerated
  kFailed,         // the solver's own failure (linear solve, line search); see message
  kTimeLimit,      // the wall-clock limit (SolveOptions::time_limit_s) was reached first
};
const char* ToString(EquilibriumTermination termination);
// Throws std::invalid_argument for an unknown name.
EquilibriumTermination EquilibriumTerminationFromString(const std::string& name);

// Whether the equilibrium is a local minimum of the potential energy on the rod-length
// constraint manifold (rigid motions aside).
enum class Stability { kNotComputed, kStable, kUnstable };
const char* ToString(Stability stability);

// Per-iteration trace of a dynamic relaxation (the paper's Fig. 2).
struct EquilibriumTrace {
  std::vector<double> kinetic_energy;  // J, eq. (6), after each iteration
  std::vector<double> force_sum;       // Σ_i |F_i| over nodes, N (after the rods' reactions)
  std::vector<int> peaks;              // iterations at which a kinetic-energy peak was detected
};

// The outcome of one equilibrium solve. NaN marks a value that was not computed.
struct EquilibriumResult {
  EquilibriumTermination termination = EquilibriumTermination::kFailed;
  std::string message;                 // one human-readable line
  bool converged() const { return termination == EquilibriumTermination::kConverged; }

  Positions positions;                 // final node positions, 3 × #nodes, m
  int iterations = 0;                  // solver iterations (DR time steps, Newton steps)
  int energy_peaks = 0;                // DR: kinetic-energy peaks (restarts); 0 for others
  double residual = std::numeric_limits<double>::quiet_NaN();  // largest residual nodal force, N
  double max_rod_length_error = std::numeric_limits<double>::quiet_NaN();  // worst relative error
  double max_rod_length_error_during_run = std::numeric_limits<double>::quiet_NaN();  // over all iterations
  Stability stability = Stability::kNotComputed;

  // Loads other than the cables' at each node, 3 × #nodes, N: gravity and the ground's reactions
  // of the grounded solvers (optim/grounded_statics.h); empty for the weightless solvers. Solve()
  // adds them to the cable forces for the residual and the rod compressions.
  Positions external_forces;
  Eigen::VectorXd cable_lengths;       // m, one per cable
  Eigen::VectorXd cable_tensions;      // N, one per cable (actuation + elastic)
  Eigen::VectorXd rod_compressions;    // N, one per rod (> 0: compressed)
  double wall_time_s = std::numeric_limits<double>::quiet_NaN();

  std::optional<EquilibriumTrace> trace;  // filled when the solver was asked to record it

  std::string BriefReport() const;
};

// Options common to every solver.
struct SolveOptions {
  // Start configuration, 3 × #nodes; empty means the structure's initial positions.
  Positions start;
  // Record the per-iteration trace (DR only; others ignore it).
  bool record_trace = false;
  // Wall-clock limit for the solve, s, > 0 (infinity: none). Reaching it ends the solve with
  // kTimeLimit and the latest positions; solvers check it every few iterations (DR every 64 time
  // steps, Newton every step, Ceres through its own time limit), so a solve overruns it by at
  // most one such stretch. Results that hit it depend on machine speed: leave it infinite where
  // reproducibility matters.
  double time_limit_s = std::numeric_limits<double>::infinity();
};

// What a solver's DoSolve gets besides the validated start: the trace request and the deadline.
struct SolveControl {
  bool record_trace = false;
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
  bool has_deadline() const { return deadline != std::chrono::steady_clock::time_point::max(); }
  // True once the deadline has passed (never when there is none).
  bool TimeUp() const { return has_deadline() && std::chrono::steady_clock::now() >= deadline; }
  // Seconds left until the deadline (infinity when none, 0 once passed).
  double SecondsLeft() const;
};

class EquilibriumSolver {
 public:
  virtual ~EquilibriumSolver() = default;

  // Finds the equilibrium of `structure` under the actuation forces `actuation` (N, one per
  // cable, in cable order), starting from options.start or the structure's initial positions.
  // Throws std::invalid_argument for input that is not acceptable (wrong size, non-finite
  // values, a start of the wrong shape or with a rod whose ends coincide or that its coordinates'
  // rounding swallows (ProjectOntoRodLengths, statics.h), a time limit that is not > 0);
  // non-convergence is reported in the result (so is a "converged" solve in which a pulling cable
  // has coincident ends, whose force has no direction: kDiverged). Fills the
  // cable lengths and tensions, rod compressions, residual, rod-length error and wall time.
  // Thread-safe: a solver holds no mutable state, so one instance may serve many threads.
  EquilibriumResult Solve(const Structure& structure, const Eigen::VectorXd& actuation,
                          const SolveOptions& options = {}) const;

  // Short registry name: "dr", "newton", "ceres".
  virtual std::string Name() const = 0;

 protected:
  // `start` is validated and already projected onto the rod lengths. Must set termination,
  // message, positions, iterations (and energy_peaks, trace, stability where it applies), and
  // end with kTimeLimit soon after control.TimeUp() becomes true.
  virtual EquilibriumResult DoSolve(const Structure& structure, const Eigen::VectorXd& actuation,
                                    const Positions& start, const SolveControl& control) const = 0;
};

}  // namespace tensegrity
