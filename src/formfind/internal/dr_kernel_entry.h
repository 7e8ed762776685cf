// The dispatch over the kernel's specialisations (dr_kernel.h: rod constraint × back-step ×
// trace × own masses) from the options, and the entry point of each instruction set's copy of
// the kernel: dr_relax.cc (the baseline, SSE2 on x86-64), dr_kernel_avx2.cc and
// dr_kernel_avx512.cc, each compiled for its instruction set with -ffp-contract=off. All give
// the same results bit for bit (dr_lanes.h). Internal to formfind; not installed.
#pragma once

#include "formfind/dynamic_relaxation.h"
#include "formfind/equilibrium.h"
#include "formfind/internal/dr_batch_kernel.h"
#include "formfind/internal/dr_kernel.h"
#include "formfind/internal/dr_problem.h"
#include "formfind/internal/dr_relax.h"

namespace tensegrity::dr_internal {

// Relaxes `p` (state[0] holding the start in the kernel's node order, everything else zero),
// with the kernel compiled for one instruction set; dr_relax.cc calls the one BestKernel picks.
Outcome RelaxBaseline(const Problem& p, const DynamicRelaxationOptions& options,
                      NodeState state[2], const Scratch& scratch, const Masses& masses,
                      const SolveControl& control, EquilibriumTrace* trace);
Outcome RelaxAvx2(const Problem& p, const DynamicRelaxationOptions& options, NodeState state[2],
                  const Scratch& scratch, const Masses& masses, const SolveControl& control,
                  EquilibriumTrace* trace);
Outcome RelaxAvx512(const Problem& p, const DynamicRelaxationOptions& options,
                    NodeState state[2], const Scratch& scratch, const Masses& masses,
                    const SolveControl& control, EquilibriumTrace* trace);

// The batch kernel (dr_batch_kernel.h) of each instruction set, for BatchKernelHandles options,
// and its lanes.
void RelaxBatchBaseline(const Problem& p, const DynamicRelaxationOptions& options,
                        const SolveControl& control, const BatchJob& job);
void RelaxBatchAvx2(const Problem& p, const DynamicRelaxationOptions& options,
                    const SolveControl& control, const BatchJob& job);
void RelaxBatchAvx512(const Problem& p, const DynamicRelaxationOptions& options,
                      const SolveControl& control, const BatchJob& job);
int BatchLanesBaseline();
int BatchLanesAvx2();
int BatchLanesAvx512();

inline namespace TENSEGRITY_DR_ISA {

// The eight specialisations of Relax (rod constraint × back-step × trace × own masses; kPaper
// with its own masses is refused by IsValid, so six are reachable).
template <bool kPaper, bool kBackStep, bool kMasses>
Outcome RelaxWithTrace(const SolveControl& control, const Problem& p,
                       const DynamicRelaxationOptions& options, NodeState state[2],
                       const Scratch& scratch, const Masses& masses, EquilibriumTrace* trace) {
  return control.record_trace
             ? Relax<kPaper, kBackStep, true, kMasses>(p, options, state, scratch, masses,
                                                       control, trace)
             : Relax<kPaper, kBackStep, false, kMasses>(p, options, state, scratch, masses,
                                                        control, trace);
}

// kPaper with its own masses is refused by IsValid.
template <bool kPaper, bool kBackStep>
Outcome RelaxWithMasses(const SolveControl& control, const Problem& p,
                        const DynamicRelaxationOptions& options, NodeState state[2],
                        const Scratch& scratch, const Masses& masses, EquilibriumTrace* trace) {
  if constexpr (kPaper) {
    return RelaxWithTrace<kPaper, kBackStep, false>(control, p, options, state, scratch, masses,
                                                    trace);
  } else {
    return options.mass_scheme == MassScheme::kUniform
               ? RelaxWithTrace<kPaper, kBackStep, false>(control, p, options, state, scratch,
                                                          masses, trace)
               : RelaxWithTrace<kPaper, kBackStep, true>(control, p, options, state, scratch,
                                                         masses, trace);
  }
}



// The specialisation `options` call for.
inline Outcome RelaxWithOptions(const Problem& p, const DynamicRelaxationOptions& options,
                                NodeState state[2], const Scratch& scratch, const Masses& masses,
                                const SolveControl& control, EquilibriumTrace* trace) {
  if (options.rod_constraint == RodConstraint::kPaper) {
    return options.back_step
               ? RelaxWithMasses<true, true>(control, p, options, state, scratch, masses, trace)
               : RelaxWithMasses<true, false>(control, p, options, state, scratch, masses, trace);
  }
  return options.back_step
             ? RelaxWithMasses<false, true>(control, p, options, state, scratch, masses, trace)
             : RelaxWithMasses<false, false>(control, p, options, state, scratch, masses, trace);
}

}  // namespace TENSEGRITY_DR_ISA
}  // namespace tensegrity::dr_internal
