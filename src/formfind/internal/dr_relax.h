// The entry points of the dynamic-relaxation kernel (dr_kernel.h) for DynamicRelaxation
// (formfind/dynamic_relaxation.h): they own the kernel's buffers, move positions between the
// structure's node order and the kernel's, and pick the kernel's compile-time specialisation
// from the options. Internal to formfind; not installed.
#pragma once

#include <limits>
#include <vector>

#include <Eigen/Core>

#include "formfind/dynamic_relaxation.h"
#include "formfind/equilibrium.h"
#include "formfind/internal/dr_problem.h"

namespace tensegrity::dr_internal {

// The masses' safeguard (the kernel's Relax): a rise of the potential energy between restarts by
// more than this relative amount multiplies every later mass by kMassRaise.
constexpr double kEnergyRounding = 1e-12;
constexpr double kMassRaise = 2.0;

// What a run of the kernel ended with.
struct Outcome {
  EquilibriumTermination termination = EquilibriumTermination::kFailed;
  int iterations = 0;
  int energy_peaks = 0;
  double residual = std::numeric_limits<double>::quiet_NaN();  // largest residual force, N
  double max_rod_error = 0;
  bool final_in_first = true;  // the final positions are in the first of the two buffers
  int mass_raises = 0;         // times the masses were made kMassRaise times heavier
};


// The copies of the kernel (dr_kernel_entry.h), by instruction set; all give the same bits.
enum class KernelIsa {
  kBaseline,  // SSE2 on x86-64 (two lanes), plain doubles elsewhere
  kAvx2,      // four lanes
  kAvx512,    // eight lanes (AVX-512F)
};
const char* ToString(KernelIsa isa);  // "baseline", "avx2", "avx512"
// True when this build has the copy and this CPU (and its operating system) can run it.
bool KernelIsaAvailable(KernelIsa isa);
// The widest available copy, decided once per process; the environment variable
// TENSEGRITY_DR_KERNEL=baseline|avx2|avx512 caps it (for benchmarks and checks; an unknown
// value is ignored).
KernelIsa BestKernelIsa();

// Relaxes `problem` from `start` (3 × #nodes, m, the structure's node order) with `options`
// (valid) under `control`. Writes the final positions (the structure's node order; `start` when
// the run diverged) to *positions and, when control.record_trace, the trace to *trace.
// Runs the copy BestKernelIsa() names, or `isa` (which must be available).
Outcome RelaxProblem(const Problem& problem, const DynamicRelaxationOptions& options,
                     const Positions& start, const SolveControl& control, EquilibriumTrace* trace,
                     Positions* positions);
Outcome RelaxProblem(const Problem& problem, const DynamicRelaxationOptions& options,
                     const Positions& start, const SolveControl& control, EquilibriumTrace* trace,
                     Positions* positions, KernelIsa isa);

// ---- Many equilibria of one structure at once (dr_batch_kernel.h) ----------------------------

// True when the batch kernel runs `options` (RodConstraint::kProjection with MassScheme::kUniform,
// back-step or not); RelaxBatch solves other options one equilibrium at a time.
bool BatchKernelHandles(const DynamicRelaxationOptions& options);

// One call of an instruction set's batch kernel (dr_kernel_entry.h).
struct BatchJob {
  int count = 0;                             // equilibria
  const double* const* actuations = nullptr;  // count pointers to #cables forces each, N
  const double* start = nullptr;  // the start, x (#nodes, kernel order), then y, then z, m
  Outcome* outcomes = nullptr;    // count
  double* positions = nullptr;    // count × 3 #nodes: each one's final x, y, z like start, m
  double* workspace = nullptr;    // BatchWorkspaceSize(problem, lanes) doubles, all zero
};

// Lanes (equilibria per register) of the batch kernel of `isa`.
int BatchLanes(KernelIsa isa);

// Relaxes `problem` (whose own actuation is not used) under each of `actuations` (#cables forces
// each, N, finite) from `start` (3 × #nodes, m, the structure's node order, as Solve() passes it
// to DoSolve) with `options` (valid) under `control` (no trace), over `threads` >= 1 threads
// (contiguous shares of the list). outcomes[k] and positions[k] are what RelaxProblem gives for
// actuations[k], bit for bit, whatever the thread count: with the batch kernel (several
// equilibria per register) where BatchKernelHandles(options) and a thread's share fills its lanes,
// else one RelaxProblem each.
// Runs the copy BestKernelIsa() names, or `isa` (which must be available).
void RelaxBatch(const Problem& problem, const DynamicRelaxationOptions& options,
                const Positions& start, const std::vector<const double*>& actuations,
                const SolveControl& control, int threads, std::vector<Outcome>* outcomes,
                std::vector<Positions>* positions);
void RelaxBatch(const Problem& problem, const DynamicRelaxationOptions& options,
                const Positions& start, const std::vector<const double*>& actuations,
                const SolveControl& control, int threads, std::vector<Outcome>* outcomes,
                std::vector<Positions>* positions, KernelIsa isa);

// The fictitious nodal masses (kg, the structure's node order) that MassScheme::kStiffness or
// kAdaptiveTimeStep of `options` (valid) gives at `positions` (3 × #nodes, m, finite), before any
// raise by the safeguard (dynamic_relaxation.h, FictitiousNodalMasses).
Eigen::VectorXd StiffnessMasses(const Problem& problem, const Positions& positions,
                                const DynamicRelaxationOptions& options);

}  // namespace tensegrity::dr_internal
