// The lane library of the dynamic-relaxation kernel (dr_kernel.h): one double (D1), two in one
// register where SSE2 is available (D2, every x86-64), four with AVX2 (D4), eight with AVX-512F
// (D8), with the same IEEE operations lane by lane. Internal to formfind; not installed.
#pragma once

#include <algorithm>
#include <cmath>

#if defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#elif defined(__SSE2__)
#include <emmintrin.h>
#endif

// The instruction set this translation unit is compiled for names the namespace of the lanes
// and of the kernel (dr_kernel.h), so that the copies in translation units compiled for
// different instruction sets never meet at link time.
#if defined(__AVX512F__)
#define TENSEGRITY_DR_ISA avx512
#elif defined(__AVX2__)
#define TENSEGRITY_DR_ISA avx2
#else
#define TENSEGRITY_DR_ISA baseline
#endif

namespace tensegrity::dr_internal {
inline namespace TENSEGRITY_DR_ISA {

// For Step and its loop bodies, which must be inlined into Relax (see StepArrays).
#if defined(__GNUC__)
#define TENSEGRITY_DR_ALWAYS_INLINE inline __attribute__((always_inline))
#define TENSEGRITY_DR_LAMBDA_INLINE __attribute__((always_inline))
#else
#define TENSEGRITY_DR_ALWAYS_INLINE inline
#define TENSEGRITY_DR_LAMBDA_INLINE
#endif

// ---- Lanes --------------------------------------------------------------------------------------
// The kernel is written once over a lane type V: D1 is one double; D2, where SSE2 is available
// (every x86-64), two in one register, for two cables or two rods at a time. Every operation is
// the IEEE double operation the scalar code would do, lane by lane: SSE2 rounds each lane exactly
// as its scalar instruction does, and nothing is fused, reordered or approximated. So a rod
// computed in either lane of a D2 gets bit for bit the values a rod-by-rod loop gives it, on
// every machine. What depends on the order of the rods or cables (the sums and maxima over
// them) is taken lane by lane in index order (Lane()).
struct D1 {
  static constexpr int kLanes = 1;
  double v;
};
inline D1 operator+(D1 a, D1 b) { return {a.v + b.v}; }
inline D1 operator-(D1 a, D1 b) { return {a.v - b.v}; }
inline D1 operator*(D1 a, D1 b) { return {a.v * b.v}; }
inline D1 operator/(D1 a, D1 b) { return {a.v / b.v}; }
inline D1 Sqrt(D1 a) { return {std::sqrt(a.v)}; }
inline D1 Abs(D1 a) { return {std::abs(a.v)}; }
// std::max(a, 0.0), that is a < 0 ? 0 : a (NaN and −0 pass unchanged).
inline D1 MaxWithZero(D1 a) { return {std::max(a.v, 0.0)}; }
// a > 0 ? b : +0.
inline D1 IfPositive(D1 a, D1 b) { return {a.v > 0 ? b.v : 0.0}; }
// a < b ? x : y.
inline D1 IfLess(D1 a, D1 b, D1 x, D1 y) { return {a.v < b.v ? x.v : y.v}; }
// a < b in every lane.
inline bool AllLess(D1 a, D1 b) { return a.v < b.v; }
// w > v ? w : v lane by lane (maxpd's rule; KeepWorst's but for a tie of +0 and −0, as Worst).
inline D1 Larger(D1 w, D1 v) { return {w.v > v.v ? w.v : v.v}; }
inline double Lane(D1 a, int) { return a.v; }
inline void Store(double* p, D1 a) { *p = a.v; }
// A running maximum over lanes (KeepWorst, below, of each lane in turn: NaN let through). Where
// SSE2 is available it stays in lane 0 of a register, raised by maxsd(w, v) = w > v ? w : v:
// KeepWorst's `v <= w ? w : v` for every w and v but a tie of +0 and −0, and its values
// (squared forces, absolute errors) are never −0.
#if defined(__SSE2__)
struct Worst {
  __m128d v;
};
inline Worst MakeWorst(double value) { return {_mm_set_sd(value)}; }
inline double Value(Worst worst) { return _mm_cvtsd_f64(worst.v); }
inline void KeepWorstLanes(D1 a, Worst* worst) {
  worst->v = _mm_max_sd(worst->v, _mm_set1_pd(a.v));
}
#else
struct Worst {
  double v;
};
inline Worst MakeWorst(double value) { return {value}; }
inline double Value(Worst worst) { return worst.v; }
inline void KeepWorstLanes(D1 a, Worst* worst) {
  if (!(a.v <= worst->v)) worst->v = a.v;
}
#endif
// The same for the values at the two ends of each rod: rod r's a and b, then rod r + 1's.
inline void KeepWorstEnds(D1 a, D1 b, Worst* worst) {
  KeepWorstLanes(a, worst), KeepWorstLanes(b, worst);
}

template <class V>
V Splat(double value);
// Lanes p[0], p[1], ...
template <class V>
V Load(const double* p);
// Lanes base[index[0]], base[index[1]], ...
template <class V>
V Gather(const double* base, const int* index);

template <>
inline D1 Splat<D1>(double value) {
  return {value};
}
template <>
inline D1 Load<D1>(const double* p) {
  return {*p};
}
template <>
inline D1 Gather<D1>(const double* base, const int* index) {
  return {base[index[0]]};
}

#if defined(__SSE2__)
struct D2 {
  static constexpr int kLanes = 2;
  __m128d v;
};
inline D2 operator+(D2 a, D2 b) { return {_mm_add_pd(a.v, b.v)}; }
inline D2 operator-(D2 a, D2 b) { return {_mm_sub_pd(a.v, b.v)}; }
inline D2 operator*(D2 a, D2 b) { return {_mm_mul_pd(a.v, b.v)}; }
inline D2 operator/(D2 a, D2 b) { return {_mm_div_pd(a.v, b.v)}; }
inline D2 Sqrt(D2 a) { return {_mm_sqrt_pd(a.v)}; }
inline D2 Abs(D2 a) { return {_mm_andnot_pd(_mm_set1_pd(-0.0), a.v)}; }
// maxpd(0, a) is 0 > a ? 0 : a: std::max(a, 0.0), NaN and −0 included.
inline D2 MaxWithZero(D2 a) { return {_mm_max_pd(_mm_setzero_pd(), a.v)}; }
inline D2 IfPositive(D2 a, D2 b) { return {_mm_and_pd(b.v, _mm_cmpgt_pd(a.v, _mm_setzero_pd()))}; }
inline D2 IfLess(D2 a, D2 b, D2 x, D2 y) {
  const __m128d less = _mm_cmplt_pd(a.v, b.v);
  return {_mm_or_pd(_mm_and_pd(less, x.v), _mm_andnot_pd(less, y.v))};
}
inline bool AllLess(D2 a, D2 b) { return _mm_movemask_pd(_mm_cmplt_pd(a.v, b.v)) == 0x3; }
inline D2 Larger(D2 w, D2 v) { return {_mm_max_pd(w.v, v.v)}; }
inline double Lane(D2 a, int lane) {
  return _mm_cvtsd_f64(lane == 0 ? a.v : _mm_unpackhi_pd(a.v, a.v));
}
inline void Store(double* p, D2 a) { _mm_storeu_pd(p, a.v); }
inline void KeepWorstLanes(D2 a, Worst* worst) {
  worst->v = _mm_max_sd(_mm_max_sd(worst->v, a.v), _mm_unpackhi_pd(a.v, a.v));
}
inline void KeepWorstEnds(D2 a, D2 b, Worst* worst) {
  const __m128d first = _mm_unpacklo_pd(a.v, b.v), second = _mm_unpackhi_pd(a.v, b.v);
  worst->v = _mm_max_sd(_mm_max_sd(worst->v, first), _mm_unpackhi_pd(first, first));
  worst->v = _mm_max_sd(_mm_max_sd(worst->v, second), _mm_unpackhi_pd(second, second));
}
template <>
inline D2 Splat<D2>(double value) {
  return {_mm_set1_pd(value)};
}
template <>
inline D2 Load<D2>(const double* p) {
  return {_mm_loadu_pd(p)};
}
template <>
inline D2 Gather<D2>(const double* base, const int* index) {
  return {_mm_loadh_pd(_mm_load_sd(base + index[0]), base + index[1])};
}
#endif

#if defined(__AVX2__)
// Four lanes (AVX2), the same operations as D2 lane by lane (vaddpd, vsqrtpd, ... round each
// lane as their SSE2 forms do; the compares are the ordered, quiet forms of cmpltpd/cmpgtpd,
// which give the same masks). Needs -ffp-contract=off: nothing may be fused into an FMA.
struct D4 {
  static constexpr int kLanes = 4;
  __m256d v;
};
inline D4 operator+(D4 a, D4 b) { return {_mm256_add_pd(a.v, b.v)}; }
inline D4 operator-(D4 a, D4 b) { return {_mm256_sub_pd(a.v, b.v)}; }
inline D4 operator*(D4 a, D4 b) { return {_mm256_mul_pd(a.v, b.v)}; }
inline D4 operator/(D4 a, D4 b) { return {_mm256_div_pd(a.v, b.v)}; }
inline D4 Sqrt(D4 a) { return {_mm256_sqrt_pd(a.v)}; }
inline D4 Abs(D4 a) { return {_mm256_andnot_pd(_mm256_set1_pd(-0.0), a.v)}; }
inline D4 MaxWithZero(D4 a) { return {_mm256_max_pd(_mm256_setzero_pd(), a.v)}; }
inline D4 IfPositive(D4 a, D4 b) {
  return {_mm256_and_pd(b.v, _mm256_cmp_pd(a.v, _mm256_setzero_pd(), _CMP_GT_OQ))};
}
inline D4 IfLess(D4 a, D4 b, D4 x, D4 y) {
  return {_mm256_blendv_pd(y.v, x.v, _mm256_cmp_pd(a.v, b.v, _CMP_LT_OQ))};
}
inline bool AllLess(D4 a, D4 b) {
  return _mm256_movemask_pd(_mm256_cmp_pd(a.v, b.v, _CMP_LT_OQ)) == 0xf;
}
inline D4 Larger(D4 w, D4 v) { return {_mm256_max_pd(w.v, v.v)}; }
// The two halves of a D4: lanes 0-1 and 2-3.
inline D2 Low(D4 a) { return {_mm256_castpd256_pd128(a.v)}; }
inline D2 High(D4 a) { return {_mm256_extractf128_pd(a.v, 1)}; }
inline double Lane(D4 a, int lane) { return Lane(lane < 2 ? Low(a) : High(a), lane % 2); }
inline void Store(double* p, D4 a) { _mm256_storeu_pd(p, a.v); }
inline void KeepWorstLanes(D4 a, Worst* worst) {
  KeepWorstLanes(Low(a), worst), KeepWorstLanes(High(a), worst);
}
inline void KeepWorstEnds(D4 a, D4 b, Worst* worst) {
  KeepWorstEnds(Low(a), Low(b), worst), KeepWorstEnds(High(a), High(b), worst);
}
template <>
inline D4 Splat<D4>(double value) {
  return {_mm256_set1_pd(value)};
}
template <>
inline D4 Load<D4>(const double* p) {
  return {_mm256_loadu_pd(p)};
}
template <>
inline D4 Gather<D4>(const double* base, const int* index) {
  return {_mm256_set_m128d(Gather<D2>(base, index + 2).v, Gather<D2>(base, index).v)};
}
#endif

#if defined(__AVX512F__)
// Eight lanes (AVX-512F), likewise: the compares give masks, and a masked move or blend picks
// the same lanes as D2's and/or.
struct D8 {
  static constexpr int kLanes = 8;
  __m512d v;
};
inline D8 operator+(D8 a, D8 b) { return {_mm512_add_pd(a.v, b.v)}; }
inline D8 operator-(D8 a, D8 b) { return {_mm512_sub_pd(a.v, b.v)}; }
inline D8 operator*(D8 a, D8 b) { return {_mm512_mul_pd(a.v, b.v)}; }
inline D8 operator/(D8 a, D8 b) { return {_mm512_div_pd(a.v, b.v)}; }
inline D8 Sqrt(D8 a) { return {_mm512_sqrt_pd(a.v)}; }
inline D8 Abs(D8 a) { return {_mm512_abs_pd(a.v)}; }
inline D8 MaxWithZero(D8 a) { return {_mm512_max_pd(_mm512_setzero_pd(), a.v)}; }
inline D8 IfPositive(D8 a, D8 b) {
  return {_mm512_maskz_mov_pd(_mm512_cmp_pd_mask(a.v, _mm512_setzero_pd(), _CMP_GT_OQ), b.v)};
}
inline D8 IfLess(D8 a, D8 b, D8 x, D8 y) {
  return {_mm512_mask_blend_pd(_mm512_cmp_pd_mask(a.v, b.v, _CMP_LT_OQ), y.v, x.v)};
}
inline bool AllLess(D8 a, D8 b) { return _mm512_cmp_pd_mask(a.v, b.v, _CMP_LT_OQ) == 0xff; }
inline D8 Larger(D8 w, D8 v) { return {_mm512_max_pd(w.v, v.v)}; }
// The two halves of a D8: lanes 0-3 and 4-7.
inline D4 Low(D8 a) { return {_mm512_castpd512_pd256(a.v)}; }
inline D4 High(D8 a) { return {_mm512_extractf64x4_pd(a.v, 1)}; }
inline double Lane(D8 a, int lane) { return Lane(lane < 4 ? Low(a) : High(a), lane % 4); }
inline void Store(double* p, D8 a) { _mm512_storeu_pd(p, a.v); }
inline void KeepWorstLanes(D8 a, Worst* worst) {
  KeepWorstLanes(Low(a), worst), KeepWorstLanes(High(a), worst);
}
inline void KeepWorstEnds(D8 a, D8 b, Worst* worst) {
  KeepWorstEnds(Low(a), Low(b), worst), KeepWorstEnds(High(a), High(b), worst);
}
template <>
inline D8 Splat<D8>(double value) {
  return {_mm512_set1_pd(value)};
}
template <>
inline D8 Load<D8>(const double* p) {
  return {_mm512_loadu_pd(p)};
}
template <>
inline D8 Gather<D8>(const double* base, const int* index) {
  return {_mm512_insertf64x4(_mm512_castpd256_pd512(Gather<D4>(base, index).v),
                             Gather<D4>(base, index + 4).v, 1)};
}
#endif

// The widest lanes this translation unit is compiled for (dr_kernel.h's loops go over groups of
// Wide, then of each narrower type, then single lanes), and the next narrower type of each.
#if defined(__AVX512F__)
using Wide = D8;
#elif defined(__AVX2__)
using Wide = D4;
#elif defined(__SSE2__)
using Wide = D2;
#else
using Wide = D1;
#endif
template <class V>
struct Narrower;
#if defined(__SSE2__)
template <>
struct Narrower<D2> {
  using type = D1;
};
#endif
#if defined(__AVX2__)
template <>
struct Narrower<D4> {
  using type = D2;
};
#endif
#if defined(__AVX512F__)
template <>
struct Narrower<D8> {
  using type = D4;
};
#endif

// Calls body.template operator()<V>(i) for the groups i, i + V::kLanes, ... that fit in
// [begin, end), V from Wide down to D1: each index once, in increasing order.
template <class V = Wide, class Body>
TENSEGRITY_DR_ALWAYS_INLINE void ForEachGroup(int begin, int end, Body& body) {
  int i = begin;
  for (; i + V::kLanes <= end; i += V::kLanes) body.template operator()<V>(i);
  if constexpr (V::kLanes > 1) ForEachGroup<typename Narrower<V>::type>(i, end, body);
}

// Keeps the larger of `worst` and `value`, letting NaN through so that it cannot hide.
inline void KeepWorst(double value, double* worst) {
  if (!(value <= *worst)) *worst = value;
}

}  // namespace TENSEGRITY_DR_ISA
}  // namespace tensegrity::dr_internal
