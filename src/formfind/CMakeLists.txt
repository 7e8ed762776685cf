# Structure model, loaders, dynamic relaxation, evaluation. Eigen and file formats only:
# this library must never need Ceres, NLopt or Ipopt.
# internal/: the dynamic-relaxation kernel and its helpers (not installed).
set(formfind_sources
  atomic_file.cc
  closed_forms.cc
  dynamic_relaxation.cc
  equilibrium.cc
  evaluation.cc
  json.cc
  landing.cc
  model_json.cc
  model_spec.cc
  ntrt_yaml.cc
  robot_presets.cc
  statics.cc
  structure.cc
  tower.cc
  internal/dr_problem.cc
  internal/dr_relax.cc
  internal/dr_kernel_avx2.cc
  internal/dr_kernel_avx512.cc)
tensegrity_add_library(formfind
  SOURCES ${formfind_sources}
  PUBLIC_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json  # formfind/json.h exposes nlohmann::json
  PRIVATE_DEPS yaml-cpp)

# The dynamic-relaxation kernel's copies (internal/dr_kernel_entry.h): every one without FMA
# contraction, so that each lane rounds as the baseline's does; on x86-64 also an AVX2 and an
# AVX-512F copy, picked at run time from what the CPU supports (internal/dr_relax.cc).
# Unoptimised builds emit out-of-line copies of the standard library's and Eigen's inline
# functions in every translation unit, the wider ones included, and the linker keeps one of
# them: on a CPU without AVX2 such a build may need TENSEGRITY_DR_WIDE_KERNELS=OFF (optimised
# builds inline them; checked with nm).
option(TENSEGRITY_DR_WIDE_KERNELS "AVX2 and AVX-512F copies of the DR kernel on x86-64" ON)
set(dr_kernel_files internal/dr_relax.cc internal/dr_kernel_avx2.cc internal/dr_kernel_avx512.cc)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_source_files_properties(${dr_kernel_files} PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
  if(TENSEGRITY_DR_WIDE_KERNELS AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
    # The wider copies see Eigen's headers (the options and result types) but use none of it:
    # Eigen stays unvectorised there, with the alignment of the rest of the build, so that no
    # type changes layout between translation units.
    set(eigen_as_elsewhere EIGEN_DONT_VECTORIZE EIGEN_MAX_ALIGN_BYTES=16
        EIGEN_MAX_STATIC_ALIGN_BYTES=16)
    set_source_files_properties(internal/dr_kernel_avx2.cc PROPERTIES
                                COMPILE_OPTIONS "-ffp-contract=off;-mavx2")
    set_source_files_properties(internal/dr_kernel_avx512.cc PROPERTIES
                                COMPILE_OPTIONS "-ffp-contract=off;-mavx512f")
    set_source_files_properties(internal/dr_relax.cc PROPERTIES
                                COMPILE_DEFINITIONS TENSEGRITY_DR_X86_DISPATCH)
    set_source_files_properties(internal/dr_kernel_avx2.cc internal/dr_kernel_avx512.cc
                                PROPERTIES COMPILE_DEFINITIONS
                                "TENSEGRITY_DR_X86_DISPATCH;${eigen_as_elsewhere}")
  endif()
endif()
