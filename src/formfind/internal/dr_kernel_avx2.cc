// The avx2 copy of the dynamic-relaxation kernel (dr_kernel_entry.h). CMake compiles this file
// with -mavx2 -ffp-contract=off on x86-64 (TENSEGRITY_DR_X86_DISPATCH); elsewhere it is empty
// and dr_relax.cc never calls it. Nothing outside the kernel's own namespace may be defined
// here: an inline function of a shared header compiled with these instructions could be the
// copy the linker keeps for the whole program.
#if defined(TENSEGRITY_DR_X86_DISPATCH)
#if !defined(__AVX2__)
#error "dr_kernel_avx2.cc must be compiled with avx2 enabled"
#endif

#include "formfind/internal/dr_kernel_entry.h"

namespace tensegrity::dr_internal {

Outcome RelaxAvx2(const Problem& p, const DynamicRelaxationOptions& options,
                  NodeState state[2], const Scratch& scratch, const Masses& masses,
                  const SolveControl& control, EquilibriumTrace* trace) {
  return RelaxWithOptions(p, options, state, scratch, masses, control, trace);
}

void RelaxBatchAvx2(const Problem& p, const DynamicRelaxationOptions& options,
                    const SolveControl& control, const BatchJob& job) {
  RelaxBatchWithOptions(p, options, control, job);
}

int BatchLanesAvx2() { return Wide::kLanes; }

}  // namespace tensegrity::dr_internal

#endif  // TENSEGRITY_DR_X86_DISPATCH
