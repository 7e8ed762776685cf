// The lane library of the dynamic-relaxation kernel (dr_kernel.h): one double (D1) or, where SSE2
// is available (every x86-64), two in one register (D2), with the same IEEE operations lane by
// lane. Internal to formfind; not installed.
#pragma once

#include <algorithm>
#include <cmath>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace tensegrity::dr_internal {

// For Step and its loop bodies, which must be inlined into Relax (see StepArrays).
#if defined(__GNUC__)
#define TENSEGRITY_DR_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define TENSEGRITY_DR_ALWAYS_INLINE inline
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
using Wide = D2;
#else
using Wide = D1;
#endif

// Keeps the larger of `worst` and `value`, letting NaN through so that it cannot hide.
inline void KeepWorst(double value, double* worst) {
  if (!(value <= *worst)) *worst = value;
}

}  // namespace tensegrity::dr_internal
