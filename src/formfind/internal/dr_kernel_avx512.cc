// The avx512 copy of the dynamic-relaxation kernel (dr_kernel_entry.h). CMake compiles this
// file with -mavx512f -ffp-contract=off on x86-64 (TENSEGRITY_DR_X86_DISPATCH); elsewhere it is
// empty and dr_relax.cc never calls it. Nothing outside the kernel's own namespace may be defined
// here: an inline function of a shared header compiled with these instructions could be the
// copy the linker keeps for the whole program.
#if defined(TENSEGRITY_DR_X86_DISPATCH)
#if !defined(__AVX512F__)
#error "dr_kernel_avx512.cc must be compiled with avx512 enabled"
#endif

// GCC 12 takes the _mm512_undefined_pd() inside _mm512_sqrt_pd and _mm512_i32gather_pd for a
// use of an uninitialised value (a false positive: those lanes are all overwritten).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "formfind/internal/dr_kernel_entry.h"

namespace tensegrity::dr_internal {

Outcome RelaxAvx512(const Problem& p, const DynamicRelaxationOptions& options,
                    NodeState state[2], const Scratch& scratch, const Masses& masses,
                    const SolveControl& control, EquilibriumTrace* trace) {
  return RelaxWithOptions(p, options, state, scratch, masses, control, trace);
}

void RelaxBatchAvx512(const Problem& p, const DynamicRelaxationOptions& options,
                    const SolveControl& control, const BatchJob& job) {
  RelaxBatchWithOptions(p, options, control, job);
}

int BatchLanesAvx512() { return Wide::kLanes; }

}  // namespace tensegrity::dr_internal

#endif  // TENSEGRITY_DR_X86_DISPATCH
