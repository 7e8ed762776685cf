// The entry points of the dynamic-relaxation kernel (dr_kernel.h) for DynamicRelaxation
// (formfind/dynamic_relaxation.h): they own the kernel's buffers, move positions between the
// structure's node order and the kernel's, and pick the kernel's compile-time specialisation
// from the options. Internal to formfind; not installed.
#pragma once

#include <limits>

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

// The fictitious nodal masses (kg, the structure's node order) that MassScheme::kStiffness or
// kAdaptiveTimeStep of `options` (valid) gives at `positions` (3 × #nodes, m, finite), before any
// raise by the safeguard (dynamic_relaxation.h, FictitiousNodalMasses).
Eigen::VectorXd StiffnessMasses(const Problem& problem, const Positions& positions,
                                const DynamicRelaxationOptions& options);

}  // namespace tensegrity::dr_internal
