#include "formfind/dynamic_relaxation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "formfind/statics.h"

namespace tensegrity {

const char* ToString(RodConstraint rod_constraint) {
  switch (rod_constraint) {
    case RodConstraint::kProjection:
      return "projection";
    case RodConstraint::kPaper:
      return "paper";
  }
  return "unknown";
}

RodConstraint RodConstraintFromString(const std::string& name) {
  for (auto r : {RodConstraint::kProjection, RodConstraint::kPaper}) {
    if (name == ToString(r)) return r;
  }
  throw std::invalid_argument("rod_constraint '" + name +
                              "': unknown; must be projection or paper");
}

const char* ToString(MassScheme mass_scheme) {
  switch (mass_scheme) {
    case MassScheme::kUniform:
      return "uniform";
    case MassScheme::kStiffness:
      return "stiffness";
    case MassScheme::kAdaptiveTimeStep:
      return "adaptive-time-step";
  }
  return "unknown";
}

MassScheme MassSchemeFromString(const std::string& name) {
  for (auto m : {MassScheme::kUniform, MassScheme::kStiffness, MassScheme::kAdaptiveTimeStep}) {
    if (name == ToString(m)) return m;
  }
  throw std::invalid_argument("mass_scheme '" + name +
                              "': unknown; must be uniform, stiffness or adaptive-time-step");
}

namespace {

std::string Fmt(double value) {
  std::ostringstream os;
  os << value;
  return os.str();
}

}  // namespace

bool DynamicRelaxationOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& message) {
    if (why) *why = message;
    return false;
  };
  if (!(std::isfinite(time_step) && time_step > 0)) {
    return bad("time_step = " + Fmt(time_step) + " s; must be finite and > 0");
  }
  if (!(std::isfinite(nodal_mass) && nodal_mass > 0)) {
    return bad("nodal_mass = " + Fmt(nodal_mass) + " kg; must be finite and > 0");
  }
  if (!(std::isfinite(force_tolerance) && force_tolerance > 0)) {
    return bad("force_tolerance = " + Fmt(force_tolerance) + " N; must be finite and > 0");
  }
  if (max_iterations < 1) {
    return bad("max_iterations = " + std::to_string(max_iterations) + "; must be >= 1");
  }
  if (rod_constraint != RodConstraint::kProjection && rod_constraint != RodConstraint::kPaper) {
    return bad("rod_constraint = " + std::to_string(static_cast<int>(rod_constraint)) +
               "; must be projection or paper");
  }
  if (mass_scheme != MassScheme::kUniform && mass_scheme != MassScheme::kStiffness &&
      mass_scheme != MassScheme::kAdaptiveTimeStep) {
    return bad("mass_scheme = " + std::to_string(static_cast<int>(mass_scheme)) +
               "; must be uniform, stiffness or adaptive-time-step");
  }
  if (!(std::isfinite(mass_safety_factor) && mass_safety_factor >= 1)) {
    return bad("mass_safety_factor = " + Fmt(mass_safety_factor) +
               "; must be finite and >= 1 (1: the leapfrog stability bound)");
  }
  if (mass_scheme != MassScheme::kUniform && rod_constraint == RodConstraint::kPaper) {
    return bad(std::string("mass_scheme = ") + ToString(mass_scheme) +
               " with rod_constraint = paper; the " + ToString(mass_scheme) +
               " masses need rod_constraint = projection (the paper's rod force holds the rod "
               "lengths at the acceleration level only, and with these longer steps they drift "
               "by up to 3 %)");
  }
  return true;
}

DynamicRelaxation::DynamicRelaxation(const DynamicRelaxationOptions& options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) {
    throw std::invalid_argument("dynamic relaxation options: " + why);
  }
}

namespace {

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

// The structure flattened for the inner loop, as structure-of-arrays in the kernel's own node
// order: rod r's node_a at position r and its node_b at #rods + r. Every node lies on exactly one
// rod (Structure guarantees it), so a loop over the rods visits every node exactly once: it
// gathers each node's cable forces, applies the rod's reaction and integrates both end nodes,
// without scattering into shared accumulators; and the ends of consecutive rods are consecutive
// in memory, so two rods go in one D2. All node indices below are kernel positions.
struct Problem {
  int num_nodes = 0, num_rods = 0, num_cables = 0;
  std::vector<int> node;  // kernel position -> the structure's node index
  std::vector<int> cable_a, cable_b;
  std::vector<double> rest_length, stiffness, actuation;  // per cable: m, N/m, N
  // The cable forces at each node: incidence[k · #nodes + j], k < max_degree, index the signed
  // cable force vectors of Scratch on node j (c: cable c's force on its node_a; #cables + c: on
  // its node_b) in cable order, padded to max_degree (the largest degree rounded up to even)
  // with the index 2·#cables of a slot that is always zero. The gather goes two at a time,
  // alike for every node: f = 0 + (g_0 + g_1) + (g_2 + g_3) + ... A padding pair adds
  // (0 + 0) = +0, which leaves f unchanged bit for bit (f starts at +0 and is never −0).
  int max_degree = 0;
  std::vector<int> incidence;
  std::vector<double> rod_inv_length, rod_half_length;
};

Problem Flatten(const Structure& structure, const Eigen::VectorXd& actuation) {
  Problem p;
  const int n = p.num_nodes = structure.num_nodes();
  const int num_rods = p.num_rods = structure.num_rods();
  const int num_cables = p.num_cables = structure.num_cables();
  std::vector<int> position(n, 0);
  p.node.resize(n);
  p.rod_inv_length.resize(num_rods), p.rod_half_length.resize(num_rods);
  for (int r = 0; r < num_rods; ++r) {
    const Rod& rod = structure.rod(r);
    position[rod.node_a] = r, position[rod.node_b] = num_rods + r;
    p.node[r] = rod.node_a, p.node[num_rods + r] = rod.node_b;
    p.rod_inv_length[r] = 1.0 / rod.length;
    p.rod_half_length[r] = 0.5 * rod.length;
  }
  p.cable_a.resize(num_cables), p.cable_b.resize(num_cables);
  p.rest_length.resize(num_cables), p.stiffness.resize(num_cables);
  p.actuation.assign(actuation.data(), actuation.data() + num_cables);
  std::vector<int> degree(n, 0);
  for (int c = 0; c < num_cables; ++c) {
    const Cable& cable = structure.cable(c);
    p.cable_a[c] = position[cable.node_a], p.cable_b[c] = position[cable.node_b];
    p.rest_length[c] = cable.rest_length, p.stiffness[c] = cable.stiffness;
    ++degree[p.cable_a[c]], ++degree[p.cable_b[c]];
  }
  for (int d : degree) p.max_degree = std::max(p.max_degree, d + d % 2);
  p.incidence.assign(static_cast<std::size_t>(p.max_degree) * n, 2 * num_cables);
  std::fill(degree.begin(), degree.end(), 0);
  for (int c = 0; c < num_cables; ++c) {
    const int a = p.cable_a[c], b = p.cable_b[c];
    p.incidence[static_cast<std::size_t>(degree[a]++) * n + a] = c;
    p.incidence[static_cast<std::size_t>(degree[b]++) * n + b] = num_cables + c;
  }
  return p;
}

// Node positions and velocities, one array per coordinate (contiguous, #nodes each, in the
// kernel's node order), and for kProjection the rods' unit axes at these positions (#rods each,
// from node_a to node_b).
struct NodeState {
  double *x, *y, *z, *vx, *vy, *vz;
  double *ex, *ey, *ez;
};

// Per-cable force vectors, 2·#cables + 1 each: the force of cable c on its node_a at c and on
// its node_b at #cables + c, N; the last entry stays zero (the padding of Problem::incidence).
// For the stiffness-based masses, also each cable's stiffness k_c + T_c/l_c at both its slots
// (the padding slot likewise zero), N/m.
struct Scratch {
  double *gx, *gy, *gz;
  double* stiffness;
};

// The nodal masses of MassScheme::kStiffness / kAdaptiveTimeStep: per node the mass and its
// inverse (kg), per rod the share of each end in the rod's mass (weight_a = m_a/(m_a + m_b), the
// fraction of a correction node b takes; weight_b likewise).
struct Masses {
  double *mass, *inv_mass;
  double *weight_a, *weight_b;
};

// Keeps the larger of `worst` and `value`, letting NaN through so that it cannot hide.
inline void KeepWorst(double value, double* worst) {
  if (!(value <= *worst)) *worst = value;
}

// The arrays CableForceVectors reads and writes, gathered once per solve for each of the two
// state buffers. CableForceVectors works on a local copy: SSE2 stores may alias anything, so
// pointers behind a reference would be reloaded after each one.
struct CableArrays {
  const double *x, *y, *z;
  const int *cable_a, *cable_b;
  const double *rest_length, *stiffness, *actuation;
  double *gx, *gy, *gz, *cable_stiffness;
  int num_cables;
};

CableArrays MakeCableArrays(const Problem& p, const NodeState& in, const Scratch& s) {
  return {in.x,
          in.y,
          in.z,
          p.cable_a.data(),
          p.cable_b.data(),
          p.rest_length.data(),
          p.stiffness.data(),
          p.actuation.data(),
          s.gx,
          s.gy,
          s.gz,
          s.stiffness,
          p.num_cables};
}

// Cables c .. c + V::kLanes − 1 of CableForceVectors (its comment says what they get).
template <class V, bool kStiffness>
TENSEGRITY_DR_ALWAYS_INLINE void CableGroup(const CableArrays& v, int c, double* energy) {
  const V dx = Gather<V>(v.x, v.cable_b + c) - Gather<V>(v.x, v.cable_a + c);
  const V dy = Gather<V>(v.y, v.cable_b + c) - Gather<V>(v.y, v.cable_a + c);
  const V dz = Gather<V>(v.z, v.cable_b + c) - Gather<V>(v.z, v.cable_a + c);
  const V length = Sqrt(dx * dx + dy * dy + dz * dz);
  const V k = Load<V>(v.stiffness + c), actuation = Load<V>(v.actuation + c);
  const V stretch = length - Load<V>(v.rest_length + c);
  // CableTension() (statics.h): actuation + (stretch > 0 ? k · stretch : 0).
  const V tension = actuation + IfPositive(stretch, k * stretch);
  const V scale = IfPositive(length, tension / length);  // coincident ends: no force
  const V gx = scale * dx, gy = scale * dy, gz = scale * dz, zero = Splat<V>(0.0);
  const int back = v.num_cables + c;
  Store(v.gx + c, gx), Store(v.gx + back, zero - gx);
  Store(v.gy + c, gy), Store(v.gy + back, zero - gy);
  Store(v.gz + c, gz), Store(v.gz + back, zero - gz);
  if constexpr (kStiffness) {
    // One cable's term of the potential energy (statics.h, PotentialEnergy), J; the group's
    // terms are added together first, then to the sum.
    const V taut = MaxWithZero(stretch);
    const V term = actuation * length + Splat<V>(0.5) * k * taut * taut;
    double group = Lane(term, 0);
    for (int lane = 1; lane < V::kLanes; ++lane) group += Lane(term, lane);
    *energy += group;
    const V stiffness = k + scale;
    Store(v.cable_stiffness + c, stiffness), Store(v.cable_stiffness + back, stiffness);
  }
}

// The force vector g_c of every cable on its node_a at in.x (eqs. (8)-(10); −g_c on node_b):
// tension by CableTension() along the unit vector from node_a to node_b. Coincident ends carry
// no force (as CableForces). Two cables at a time where SSE2 is available. With kStiffness also
// each cable's stiffness k_c + T_c/l_c (k_c whether taut or slack) into s.stiffness, and the
// potential energy (statics.h, PotentialEnergy) is returned.
template <bool kStiffness = false>
inline double CableForceVectors(const CableArrays& arrays) {
  const CableArrays v = arrays;  // a local copy, which no store can change
  const int num_cables = v.num_cables;
  double energy = 0;
  int c = 0;
  for (; c + Wide::kLanes <= num_cables; c += Wide::kLanes) {
    CableGroup<Wide, kStiffness>(v, c, &energy);
  }
  for (; c < num_cables; ++c) CableGroup<D1, kStiffness>(v, c, &energy);
  return energy;
}

// The floor of a nodal mass relative to the largest (see MassScheme::kStiffness).
constexpr double kMassFloor = 1e-6;

// Sets the masses of MassScheme kStiffness (per node) or kAdaptiveTimeStep (all equal to the
// largest) at the configuration `in`, from the cable forces and stiffnesses already in `s`
// (CableForceVectors<true> at in.x): m_i = factor · S_i, factor = λ Δt²/2, S_i the sum of the
// stiffnesses of node i's cables plus |C|/R0 of its rod, C the rod's static reaction
// ((F_a − F_b)·e)/2 (statics.h, RodCompressions), e the rod axes stored in `in` (kProjection).
// Masses below kMassFloor × the largest are raised to it; when every S_i is 0 (no cable
// stiffness or tension anywhere: no force either) every mass is `fallback`.
void UpdateMasses(const Problem& p, const NodeState& in, const Scratch& s, bool per_node,
                  double factor, double fallback, const Masses& m) {
  const int n = p.num_nodes, num_rods = p.num_rods;
  const int* incident = p.incidence.data();
  double largest = 0;
  for (int r = 0; r < num_rods; ++r) {
    const int a = r, b = num_rods + r;
    double fax = 0, fay = 0, faz = 0, fbx = 0, fby = 0, fbz = 0, sa = 0, sb = 0;
    for (int k = 0; k < p.max_degree; k += 2) {
      const int* row = incident + static_cast<std::size_t>(k) * n;
      int i = row[a], j = row[n + a];
      fax += s.gx[i] + s.gx[j], fay += s.gy[i] + s.gy[j], faz += s.gz[i] + s.gz[j];
      sa += s.stiffness[i] + s.stiffness[j];
      i = row[b], j = row[n + b];
      fbx += s.gx[i] + s.gx[j], fby += s.gy[i] + s.gy[j], fbz += s.gz[i] + s.gz[j];
      sb += s.stiffness[i] + s.stiffness[j];
    }
    const double ex = in.ex[r], ey = in.ey[r], ez = in.ez[r];
    const double compression = 0.5 * ((fax - fbx) * ex + (fay - fby) * ey + (faz - fbz) * ez);
    const double rod = std::abs(compression) * p.rod_inv_length[r];
    m.mass[a] = factor * (sa + rod), m.mass[b] = factor * (sb + rod);
    KeepWorst(std::max(m.mass[a], m.mass[b]), &largest);
  }
  if (!(largest > 0 && largest <= std::numeric_limits<double>::max())) {
    // No stiffness anywhere (or an overflow, which the step then reports as divergence).
    std::fill(m.mass, m.mass + n, largest > 0 ? largest : fallback);
  } else if (per_node) {
    const double floor = kMassFloor * largest;
    for (int i = 0; i < n; ++i) m.mass[i] = std::max(m.mass[i], floor);
  } else {
    std::fill(m.mass, m.mass + n, largest);
  }
  for (int i = 0; i < n; ++i) m.inv_mass[i] = 1.0 / m.mass[i];
  for (int r = 0; r < num_rods; ++r) {
    const double ma = m.mass[r], mb = m.mass[num_rods + r];
    const double inv_total = 1.0 / (ma + mb);
    m.weight_a[r] = ma * inv_total, m.weight_b[r] = mb * inv_total;
  }
}

// |sqrt(q) − 1| for a squared relative length q, without the square root when q is within
// 1e-8 of 1 (there |sqrt(q) − 1| = |q − 1|/2 to within a relative 1e-8·|q − 1|/4). (The lanes
// compute both and keep one: the same value.)
template <class V>
inline V RelativeLengthError(V q) {
  const V one = Splat<V>(1.0), d = Abs(q - one);
  return IfLess(d, Splat<V>(1e-8), Splat<V>(0.5) * d, Abs(Sqrt(q) - one));
}

struct StepOutcome {
  double max_residual_sq = 0;       // largest squared residual nodal force at the step's start, N²
  double kinetic_energy = 0;        // eq. (6) of the updated velocities (before the projection), J
  double kinetic_energy_after = 0;  // the same after the projection (kTrace only)
  double force_sum = 0;             // Σ_i |F_i| at the step's start (kTrace only), N
};

// The arrays and constants of a Step from one state buffer to the other, gathered once per solve
// for both directions. Relax holds them, and Step with its loop bodies is inlined into Relax, so
// they stay local: no store can change them, and they are not reloaded after each one.
struct StepArrays {
  const double *x, *y, *z, *vx, *vy, *vz, *ex, *ey, *ez;     // in
  double *out_x, *out_y, *out_z, *out_vx, *out_vy, *out_vz;  // out
  double *out_ex, *out_ey, *out_ez;
  const double *gx, *gy, *gz;
  const int* incidence;
  const double *rod_inv_length, *rod_half_length;
  const double *mass, *inv_mass, *weight_a, *weight_b;  // kMasses only
  int num_nodes, num_rods, max_degree;
  double dt, half_mass;
};

StepArrays MakeStepArrays(const Problem& p, const NodeState& in, const NodeState& out,
                          const Scratch& s, const Masses& masses, double dt, double half_mass) {
  return {in.x,
          in.y,
          in.z,
          in.vx,
          in.vy,
          in.vz,
          in.ex,
          in.ey,
          in.ez,
          out.x,
          out.y,
          out.z,
          out.vx,
          out.vy,
          out.vz,
          out.ex,
          out.ey,
          out.ez,
          s.gx,
          s.gy,
          s.gz,
          p.incidence.data(),
          p.rod_inv_length.data(),
          p.rod_half_length.data(),
          masses.mass,
          masses.inv_mass,
          masses.weight_a,
          masses.weight_b,
          p.num_nodes,
          p.num_rods,
          p.max_degree,
          dt,
          half_mass};
}

// A step's sums and maxima over the rods, taken in rod order.
struct StepSums {
  Worst max_residual_sq = MakeWorst(0.0), rod_error = MakeWorst(0.0);
  double kinetic_energy = 0, kinetic_energy_after = 0, force_sum = 0;
};

// Twice eq. (6)'s terms of a rod's two ends (divided by m for kUniform).
template <bool kMasses, class V>
TENSEGRITY_DR_ALWAYS_INLINE V KineticTerms(V vax, V vay, V vaz, V vbx, V vby, V vbz, V mass_a,
                                           V mass_b) {
  if constexpr (kMasses) {
    return mass_a * (vax * vax + vay * vay + vaz * vaz) +
           mass_b * (vbx * vbx + vby * vby + vbz * vbz);
  } else {
    return vax * vax + vay * vay + vaz * vaz + vbx * vbx + vby * vby + vbz * vbz;
  }
}

// Rods r .. r + V::kLanes − 1 of Step (its comment says what they get).
template <class V, bool kPaper, bool kTrace, bool kMasses>
TENSEGRITY_DR_ALWAYS_INLINE void RodGroup(const StepArrays& s, int r, double kick, StepSums* sums) {
  constexpr int kLanes = V::kLanes;
  const int n = s.num_nodes, a = r, b = s.num_rods + r;
  const V one = Splat<V>(1.0), half = Splat<V>(0.5);
  V fax = Splat<V>(0.0), fay = fax, faz = fax, fbx = fax, fby = fax, fbz = fax;
  const int* ia = s.incidence + a;
  const int* ib = s.incidence + b;
  for (int k = 0; k < s.max_degree; k += 2, ia += 2 * n, ib += 2 * n) {
    fax = fax + (Gather<V>(s.gx, ia) + Gather<V>(s.gx, ia + n));
    fay = fay + (Gather<V>(s.gy, ia) + Gather<V>(s.gy, ia + n));
    faz = faz + (Gather<V>(s.gz, ia) + Gather<V>(s.gz, ia + n));
    fbx = fbx + (Gather<V>(s.gx, ib) + Gather<V>(s.gx, ib + n));
    fby = fby + (Gather<V>(s.gy, ib) + Gather<V>(s.gy, ib + n));
    fbz = fbz + (Gather<V>(s.gz, ib) + Gather<V>(s.gz, ib + n));
  }
  const V inv_length = Load<V>(s.rod_inv_length + r);
  V ex, ey, ez;
  if constexpr (kPaper) {
    const V ux = Load<V>(s.x + b) - Load<V>(s.x + a), uy = Load<V>(s.y + b) - Load<V>(s.y + a),
            uz = Load<V>(s.z + b) - Load<V>(s.z + a);
    const V length = Sqrt(ux * ux + uy * uy + uz * uz);
    KeepWorstLanes(Abs(length * inv_length - one), &sums->rod_error);
    const V inv = one / length;
    ex = ux * inv, ey = uy * inv, ez = uz * inv;
  } else {
    ex = Load<V>(s.ex + r), ey = Load<V>(s.ey + r), ez = Load<V>(s.ez + r);
  }
  // Compression C = ((F_a − F_b)·e)/2: −C e on a, +C e on b leaves the residual.
  const V compression = half * ((fax - fbx) * ex + (fay - fby) * ey + (faz - fbz) * ez);
  fax = fax - compression * ex, fay = fay - compression * ey, faz = faz - compression * ez;
  fbx = fbx + compression * ex, fby = fby + compression * ey, fbz = fbz + compression * ez;
  const V residual_a = fax * fax + fay * fay + faz * faz;
  const V residual_b = fbx * fbx + fby * fby + fbz * fbz;
  KeepWorstEnds(residual_a, residual_b, &sums->max_residual_sq);
  V kick_a = Splat<V>(kick), kick_b = kick_a, weight_a = half, weight_b = half;
  V mass_a = Splat<V>(0.0), mass_b = mass_a;
  if constexpr (kMasses) {
    mass_a = Load<V>(s.mass + a), mass_b = Load<V>(s.mass + b);
    kick_a = kick_a * Load<V>(s.inv_mass + a), kick_b = kick_b * Load<V>(s.inv_mass + b);
    weight_a = Load<V>(s.weight_a + r), weight_b = Load<V>(s.weight_b + r);
    // The residuals have equal axial parts P/2, P = (F_a + F_b)·e. The reaction that gives
    // both ends the same axial acceleration P/(m_a + m_b) leaves w_a P on a and w_b P on b:
    // the residual's plus (w_a − w_b) P/2 on a, minus that on b.
    const V shift =
        (weight_a - weight_b) * half * ((fax + fbx) * ex + (fay + fby) * ey + (faz + fbz) * ez);
    fax = fax + shift * ex, fay = fay + shift * ey, faz = faz + shift * ez;
    fbx = fbx - shift * ex, fby = fby - shift * ey, fbz = fbz - shift * ez;
  }
  V vax = Load<V>(s.vx + a), vay = Load<V>(s.vy + a), vaz = Load<V>(s.vz + a);
  V vbx = Load<V>(s.vx + b), vby = Load<V>(s.vy + b), vbz = Load<V>(s.vz + b);
  if constexpr (kPaper) {
    const V wx = vbx - vax, wy = vby - vay, wz = vbz - vaz;
    const V axial = wx * ex + wy * ey + wz * ez;
    const V perpendicular_sq = MaxWithZero(wx * wx + wy * wy + wz * wz - axial * axial);
    // The rod pulls its ends together with the centripetal force of their relative rotation.
    const V centripetal = Splat<V>(s.half_mass) * perpendicular_sq * inv_length;
    fax = fax + centripetal * ex, fay = fay + centripetal * ey, faz = faz + centripetal * ez;
    fbx = fbx - centripetal * ex, fby = fby - centripetal * ey, fbz = fbz - centripetal * ez;
  }
  if constexpr (kTrace) {
    const V force =
        Sqrt(fax * fax + fay * fay + faz * faz) + Sqrt(fbx * fbx + fby * fby + fbz * fbz);
    for (int lane = 0; lane < kLanes; ++lane) sums->force_sum += Lane(force, lane);
  }
  vax = vax + kick_a * fax, vay = vay + kick_a * fay, vaz = vaz + kick_a * faz;
  vbx = vbx + kick_b * fbx, vby = vby + kick_b * fby, vbz = vbz + kick_b * fbz;
  const V energy = KineticTerms<kMasses>(vax, vay, vaz, vbx, vby, vbz, mass_a, mass_b);
  for (int lane = 0; lane < kLanes; ++lane) sums->kinetic_energy += Lane(energy, lane);
  const V dt = Splat<V>(s.dt);
  V xa = Load<V>(s.x + a) + dt * vax, ya = Load<V>(s.y + a) + dt * vay,
    za = Load<V>(s.z + a) + dt * vaz;
  V xb = Load<V>(s.x + b) + dt * vbx, yb = Load<V>(s.y + b) + dt * vby,
    zb = Load<V>(s.z + b) + dt * vbz;
  if constexpr (!kPaper) {
    // Both ends about the centre of mass (the midpoint for equal masses) onto the rod length;
    // no relative axial velocity along the new axis, momentum kept.
    const V ux = xb - xa, uy = yb - ya, uz = zb - za;
    const V inv = one / Sqrt(ux * ux + uy * uy + uz * uz);
    ex = ux * inv, ey = uy * inv, ez = uz * inv;
    Store(s.out_ex + r, ex), Store(s.out_ey + r, ey), Store(s.out_ez + r, ez);
    if constexpr (kMasses) {
      const V length = Splat<V>(2.0) * Load<V>(s.rod_half_length + r);
      const V ha = weight_b * length, hb = weight_a * length;
      const V mx = weight_a * xa + weight_b * xb, my = weight_a * ya + weight_b * yb,
              mz = weight_a * za + weight_b * zb;
      xa = mx - ha * ex, ya = my - ha * ey, za = mz - ha * ez;
      xb = mx + hb * ex, yb = my + hb * ey, zb = mz + hb * ez;
      const V axial = (vbx - vax) * ex + (vby - vay) * ey + (vbz - vaz) * ez;
      const V da = weight_b * axial, db = weight_a * axial;
      vax = vax + da * ex, vay = vay + da * ey, vaz = vaz + da * ez;
      vbx = vbx - db * ex, vby = vby - db * ey, vbz = vbz - db * ez;
    } else {
      const V h = Load<V>(s.rod_half_length + r);
      const V mx = half * (xa + xb), my = half * (ya + yb), mz = half * (za + zb);
      xa = mx - h * ex, ya = my - h * ey, za = mz - h * ez;
      xb = mx + h * ex, yb = my + h * ey, zb = mz + h * ez;
      const V half_axial = half * ((vbx - vax) * ex + (vby - vay) * ey + (vbz - vaz) * ez);
      vax = vax + half_axial * ex, vay = vay + half_axial * ey, vaz = vaz + half_axial * ez;
      vbx = vbx - half_axial * ex, vby = vby - half_axial * ey, vbz = vbz - half_axial * ez;
    }
    const V qx = xb - xa, qy = yb - ya, qz = zb - za;
    KeepWorstLanes(RelativeLengthError((qx * qx + qy * qy + qz * qz) * inv_length * inv_length),
                   &sums->rod_error);
    if constexpr (kTrace) {
      const V after = KineticTerms<kMasses>(vax, vay, vaz, vbx, vby, vbz, mass_a, mass_b);
      for (int lane = 0; lane < kLanes; ++lane) sums->kinetic_energy_after += Lane(after, lane);
    }
  }
  Store(s.out_x + a, xa), Store(s.out_y + a, ya), Store(s.out_z + a, za);
  Store(s.out_x + b, xb), Store(s.out_y + b, yb), Store(s.out_z + b, zb);
  Store(s.out_vx + a, vax), Store(s.out_vy + a, vay), Store(s.out_vz + a, vaz);
  Store(s.out_vx + b, vbx), Store(s.out_vy + b, vby), Store(s.out_vz + b, vbz);
}

// One leapfrog step from `in` to `out` (distinct buffers; `in` is left untouched):
//  - the cable forces F^s + F^a at in.x (eqs. (8)-(10), through CableTension()), unless
//    `forces_ready` (already in `s` for in.x);
//  - per rod, the axial reaction that balances its two ends (statics.h, RodCompressions) — the
//    convergence measure's reaction, whose residual is reported — and for kPaper eq. (12)'s
//    centripetal term −(m/2)|v_⊥|²/R0 (see RodConstraint::kPaper in the header);
//  - the velocity update v += kick·F (eq. (3); kick = Δt/m, or Δt/(2m) for eq. (5)) and the
//    position update x += Δt v (eq. (4));
//  - for kProjection, the rod constraint on the new positions and velocities.
// With kMasses (kProjection only) each node has its own mass (`masses`; kick is then Δt or Δt/2,
// divided per node by its mass, and half_mass is unused): the reaction in the velocity update is
// the one that gives both ends the same axial acceleration (the residual plus
// (w_a − w_b)·((F_a + F_b)·e)/2 on a, minus that on b, w the ends' mass shares), and the
// projection keeps the rod's centre of mass (MassScheme::kStiffness in the header).
// Raises *rod_error to the worst relative rod-length error seen (at in.x for kPaper, at out.x
// for kProjection). Two rods at a time where SSE2 is available, with the same values.
template <bool kPaper, bool kTrace, bool kMasses = false>
TENSEGRITY_DR_ALWAYS_INLINE StepOutcome Step(const StepArrays& arrays, const CableArrays& cables,
                                             double kick, double* rod_error,
                                             bool forces_ready = false) {
  static_assert(!(kPaper && kMasses), "the nodal-mass schemes need the projection");
  if (!forces_ready) CableForceVectors(cables);
  StepSums sums;
  sums.rod_error = MakeWorst(*rod_error);
  const int num_rods = arrays.num_rods;
  int r = 0;
  for (; r + Wide::kLanes <= num_rods; r += Wide::kLanes) {
    RodGroup<Wide, kPaper, kTrace, kMasses>(arrays, r, kick, &sums);
  }
  for (; r < num_rods; ++r) RodGroup<D1, kPaper, kTrace, kMasses>(arrays, r, kick, &sums);
  StepOutcome result;
  const double ke_scale = kMasses ? 0.5 : arrays.half_mass;
  result.max_residual_sq = Value(sums.max_residual_sq);
  result.kinetic_energy = sums.kinetic_energy * ke_scale;
  result.kinetic_energy_after =
      kPaper ? result.kinetic_energy : sums.kinetic_energy_after * ke_scale;
  result.force_sum = sums.force_sum;
  *rod_error = Value(sums.rod_error);
  return result;
}

// Projects the rods of `state` onto their lengths (positions only), stores their unit axes in
// `state`, and raises *rod_error to the worst relative rod-length error after the projection.
// The ends move about the rod's midpoint, or with `masses` about its centre of mass.
void ProjectRods(const Problem& p, const NodeState& state, double* rod_error,
                 const Masses* masses = nullptr) {
  for (int r = 0; r < p.num_rods; ++r) {
    const int a = r, b = p.num_rods + r;
    const double ux = state.x[b] - state.x[a], uy = state.y[b] - state.y[a],
                 uz = state.z[b] - state.z[a];
    const double inv = 1.0 / std::sqrt(ux * ux + uy * uy + uz * uz);
    const double ex = ux * inv, ey = uy * inv, ez = uz * inv;
    if (masses) {
      const double wa = masses->weight_a[r], wb = masses->weight_b[r];
      const double length = 2.0 * p.rod_half_length[r];
      const double ha = wb * length, hb = wa * length;
      const double mx = wa * state.x[a] + wb * state.x[b], my = wa * state.y[a] + wb * state.y[b],
                   mz = wa * state.z[a] + wb * state.z[b];
      state.x[a] = mx - ha * ex, state.y[a] = my - ha * ey, state.z[a] = mz - ha * ez;
      state.x[b] = mx + hb * ex, state.y[b] = my + hb * ey, state.z[b] = mz + hb * ez;
    } else {
      const double h = p.rod_half_length[r];
      const double mx = 0.5 * (state.x[a] + state.x[b]), my = 0.5 * (state.y[a] + state.y[b]),
                   mz = 0.5 * (state.z[a] + state.z[b]);
      state.x[a] = mx - h * ex, state.y[a] = my - h * ey, state.z[a] = mz - h * ez;
      state.x[b] = mx + h * ex, state.y[b] = my + h * ey, state.z[b] = mz + h * ez;
    }
    state.ex[r] = ex, state.ey[r] = ey, state.ez[r] = ez;
    const double qx = state.x[b] - state.x[a], qy = state.y[b] - state.y[a],
                 qz = state.z[b] - state.z[a];
    KeepWorst(std::abs(std::sqrt(qx * qx + qy * qy + qz * qz) * p.rod_inv_length[r] - 1.0),
              rod_error);
  }
}

// The worst relative rod-length error of `state`.
double RodError(const Problem& p, const NodeState& state) {
  double worst = 0;
  for (int r = 0; r < p.num_rods; ++r) {
    const int a = r, b = p.num_rods + r;
    const double ux = state.x[b] - state.x[a], uy = state.y[b] - state.y[a],
                 uz = state.z[b] - state.z[a];
    KeepWorst(std::abs(std::sqrt(ux * ux + uy * uy + uz * uz) * p.rod_inv_length[r] - 1.0), &worst);
  }
  return worst;
}

struct Outcome {
  EquilibriumTermination termination = EquilibriumTermination::kFailed;
  int iterations = 0;
  int energy_peaks = 0;
  double residual = std::numeric_limits<double>::quiet_NaN();  // largest residual force, N
  double max_rod_error = 0;
  bool final_in_first = true;  // the final positions are in the first of the two buffers
  int mass_raises = 0;         // times the masses were made kMassRaise times heavier
};

// The masses' safeguard (Relax): a rise of the potential energy between restarts by more than
// this relative amount multiplies every later mass by kMassRaise.
constexpr double kEnergyRounding = 1e-12;
constexpr double kMassRaise = 2.0;

// The kinetic-damping loop (eqs. (3)-(6)) on two state buffers that alternate as the step's
// input and output. One iteration is one force evaluation and velocity update: either a
// leapfrog step or a detected kinetic-energy peak, after which every velocity is zeroed and the
// next iteration restarts with the half step of eq. (5) from the latest configuration (or, with
// back-step, from the configuration at the peak). With kMasses the nodal masses are recomputed
// from the stiffness at the start of every restart step, from the same force evaluation.
template <bool kPaper, bool kBackStep, bool kTrace, bool kMasses>
Outcome Relax(const Problem& p, const DynamicRelaxationOptions& options, NodeState state[2],
              const Scratch& scratch, const Masses& masses, const SolveControl& control,
              EquilibriumTrace* trace) {
  const double dt = options.time_step;
  // Δt/m, eq. (3); with kMasses Δt, divided per node by its mass in Step.
  const double kick = kMasses ? dt : dt / options.nodal_mass;
  const double half_mass = 0.5 * options.nodal_mass;
  double mass_factor = 0.5 * options.mass_safety_factor * dt * dt;  // m_i = this · S_i
  const bool per_node = options.mass_scheme == MassScheme::kStiffness;
  const double tolerance_sq = options.force_tolerance * options.force_tolerance;
  const int n = p.num_nodes;
  Outcome out;
  out.max_rod_error = RodError(p, state[0]);
  if constexpr (!kPaper) ProjectRods(p, state[0], &out.max_rod_error);  // the axes
  int current = 0;
  bool restart = true;            // this step is the half step of eq. (5)
  double ke_previous = 0;         // KE after the previous step since the restart
  double ke_before_previous = 0;  // and after the one before it (for the back-step parabola)
  int steps_since_restart = 0;
  double previous_energy = 0;
  // The step and cable arrays for each direction between the two buffers.
  const StepArrays steps[2] = {
      MakeStepArrays(p, state[0], state[1], scratch, masses, dt, half_mass),
      MakeStepArrays(p, state[1], state[0], scratch, masses, dt, half_mass)};
  const CableArrays cables[2] = {MakeCableArrays(p, state[0], scratch),
                                 MakeCableArrays(p, state[1], scratch)};
  for (int iteration = 0;; ++iteration) {
    NodeState& in = state[current];
    bool forces_ready = false;
    if constexpr (kMasses) {
      if (restart) {
        const double energy = CableForceVectors<true>(cables[current]);
        // Kinetic damping only removes energy, so the potential energy falls from restart to
        // restart; a rise beyond rounding means the steps are too long for this path (a cycle
        // through a cable's slack/taut kink, say): make every mass heavier from now on.
        if (iteration > 0 &&
            energy > previous_energy + kEnergyRounding * std::abs(previous_energy)) {
          mass_factor *= kMassRaise;
          ++out.mass_raises;
        }
        previous_energy = energy;
        UpdateMasses(p, in, scratch, per_node, mass_factor, options.nodal_mass, masses);
        forces_ready = true;
      }
    }
    const StepOutcome step =
        Step<kPaper, kTrace, kMasses>(steps[current], cables[current], restart ? 0.5 * kick : kick,
                                      &out.max_rod_error, forces_ready);
    out.residual = std::sqrt(step.max_residual_sq);
    out.iterations = iteration;
    if (step.max_residual_sq < tolerance_sq) {
      out.termination = EquilibriumTermination::kConverged;
      break;
    }
    if (!(step.max_residual_sq <= std::numeric_limits<double>::max()) ||
        !std::isfinite(step.kinetic_energy)) {
      out.termination = EquilibriumTermination::kDiverged;
      break;
    }
    if (iteration == options.max_iterations) {
      out.termination = EquilibriumTermination::kMaxIterations;
      break;
    }
    if (iteration % 64 == 63 && control.TimeUp()) {
      out.termination = EquilibriumTermination::kTimeLimit;
      break;
    }
    if constexpr (kTrace) trace->force_sum.push_back(step.force_sum);
    const double ke = step.kinetic_energy;
    if (!restart && ke < ke_previous) {
      // Kinetic-energy peak: the previous step's energy is the largest seen. Discard this step.
      ++out.energy_peaks;
      if constexpr (kTrace) {
        trace->peaks.push_back(iteration);
        trace->kinetic_energy.push_back(0.0);
      }
      if constexpr (kBackStep) {
        // Parabola through the last three kinetic energies, at the half steps t − 3Δt/2,
        // t − Δt/2 and t + Δt/2; its vertex lies δ from t − Δt/2, where the positions are
        // x_t − (Δt/2) v(t − Δt/2), and v(t − Δt/2) is the velocity the step started from.
        double delta = 0;
        if (steps_since_restart >= 2) {
          const double curvature = ke_before_previous - 2 * ke_previous + ke;  // < 0 at a peak
          if (curvature < 0) {
            delta =
                std::clamp(0.5 * dt * (ke_before_previous - ke) / curvature, -0.5 * dt, 0.5 * dt);
          }
        }
        const double back = delta - 0.5 * dt;
        for (int i = 0; i < n; ++i) {
          in.x[i] += back * in.vx[i], in.y[i] += back * in.vy[i], in.z[i] += back * in.vz[i];
        }
        if constexpr (!kPaper) {
          ProjectRods(p, in, &out.max_rod_error, kMasses ? &masses : nullptr);
        } else {
          KeepWorst(RodError(p, in), &out.max_rod_error);
        }
      }
      std::fill(in.vx, in.vx + n, 0.0);
      std::fill(in.vy, in.vy + n, 0.0);
      std::fill(in.vz, in.vz + n, 0.0);
      restart = true;
      ke_previous = ke_before_previous = 0;
      steps_since_restart = 0;
      continue;
    }
    if constexpr (kTrace) trace->kinetic_energy.push_back(step.kinetic_energy_after);
    restart = false;
    ke_before_previous = ke_previous;
    ke_previous = ke;
    ++steps_since_restart;
    current = 1 - current;
  }
  out.final_in_first = current == 0;
  return out;
}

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

}  // namespace

EquilibriumResult DynamicRelaxation::DoSolve(const Structure& structure,
                                             const Eigen::VectorXd& actuation,
                                             const Positions& start,
                                             const SolveControl& control) const {
  const bool record_trace = control.record_trace;
  const Problem problem = Flatten(structure, actuation);
  const int n = structure.num_nodes();
  const int num_cables = structure.num_cables(), num_rods = structure.num_rods();
  // One allocation: two node states (6 arrays of #nodes and 3 of #rods each), cable forces
  // (and stiffnesses and masses when the masses come from the stiffness).
  const int slots = 2 * num_cables + 1;
  const bool own_masses = options_.mass_scheme != MassScheme::kUniform;
  std::vector<double> storage(
      2 * (6 * n + 3 * num_rods) + 3 * slots + (own_masses ? slots + 2 * n + 2 * num_rods : 0),
      0.0);
  double* next = storage.data();
  auto take = [&next](int count) {
    double* block = next;
    next += count;
    return block;
  };
  NodeState state[2];
  for (NodeState& s : state) {
    s.x = take(n), s.y = take(n), s.z = take(n), s.vx = take(n), s.vy = take(n), s.vz = take(n);
    s.ex = take(num_rods), s.ey = take(num_rods), s.ez = take(num_rods);
  }
  Scratch scratch;
  scratch.gx = take(slots), scratch.gy = take(slots), scratch.gz = take(slots);
  scratch.stiffness = nullptr;
  Masses masses{};
  if (own_masses) {
    scratch.stiffness = take(slots);
    masses.mass = take(n), masses.inv_mass = take(n);
    masses.weight_a = take(num_rods), masses.weight_b = take(num_rods);
  }
  for (int i = 0; i < n; ++i) {  // into the kernel's node order
    const int node = problem.node[i];
    state[0].x[i] = start(0, node), state[0].y[i] = start(1, node), state[0].z[i] = start(2, node);
  }

  EquilibriumTrace trace;
  if (record_trace) {
    const std::size_t expected = std::min(options_.max_iterations, 1 << 16);
    trace.kinetic_energy.reserve(expected);
    trace.force_sum.reserve(expected);
  }
  const bool paper = options_.rod_constraint == RodConstraint::kPaper;
  Outcome out;
  if (paper) {
    out = options_.back_step ? RelaxWithMasses<true, true>(control, problem, options_, state,
                                                           scratch, masses, &trace)
                             : RelaxWithMasses<true, false>(control, problem, options_, state,
                                                            scratch, masses, &trace);
  } else {
    out = options_.back_step ? RelaxWithMasses<false, true>(control, problem, options_, state,
                                                            scratch, masses, &trace)
                             : RelaxWithMasses<false, false>(control, problem, options_, state,
                                                             scratch, masses, &trace);
  }

  EquilibriumResult result;
  result.termination = out.termination;
  result.iterations = out.iterations;
  result.energy_peaks = out.energy_peaks;
  result.max_rod_length_error_during_run = out.max_rod_error;
  if (out.termination == EquilibriumTermination::kDiverged) {
    result.positions = start;  // the last state is meaningless; hand back the start
  } else {
    const NodeState& final_state = state[out.final_in_first ? 0 : 1];
    result.positions.resize(3, n);
    for (int i = 0; i < n; ++i) {
      result.positions.col(problem.node[i]) << final_state.x[i], final_state.y[i], final_state.z[i];
    }
  }
  if (record_trace) result.trace = std::move(trace);

  std::ostringstream os;
  switch (out.termination) {
    case EquilibriumTermination::kConverged:
      os << "largest residual nodal force " << out.residual << " N < tolerance "
         << options_.force_tolerance << " N";
      break;
    case EquilibriumTermination::kMaxIterations:
      os << "iteration cap " << options_.max_iterations
         << " reached with largest residual nodal force " << out.residual << " N >= tolerance "
         << options_.force_tolerance << " N";
      break;
    case EquilibriumTermination::kDiverged:
      os << "a non-finite force or velocity at iteration " << out.iterations;
      if (options_.mass_scheme == MassScheme::kUniform) {
        os << " (time_step " << options_.time_step << " s too large for nodal_mass "
           << options_.nodal_mass << " kg and the cable stiffness?)";
      }
      os << "; positions are the start";
      break;
    case EquilibriumTermination::kFailed:
      os << "internal error";
      break;
    case EquilibriumTermination::kTimeLimit:
      os << "wall-clock limit reached after " << out.iterations
         << " iterations with largest residual nodal force " << out.residual << " N";
      break;
  }
  os << " (" << ToString(options_.rod_constraint) << " rod constraint"
     << (options_.back_step ? ", back-step" : "");
  if (options_.mass_scheme != MassScheme::kUniform) {
    os << ", " << ToString(options_.mass_scheme) << " masses, safety factor "
       << options_.mass_safety_factor;
    if (out.mass_raises > 0) {
      os << " raised to " << options_.mass_safety_factor * std::pow(kMassRaise, out.mass_raises)
         << " after " << out.mass_raises << " potential-energy rise"
         << (out.mass_raises > 1 ? "s" : "") << " between restarts";
    }
  }
  os << ")";
  result.message = os.str();
  return result;
}

Eigen::VectorXd FictitiousNodalMasses(const Structure& structure, const Positions& positions,
                                      const Eigen::VectorXd& actuation,
                                      const DynamicRelaxationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) {
    throw std::invalid_argument("dynamic relaxation options: " + why);
  }
  ValidateActuation(structure, actuation);
  const int n = structure.num_nodes();
  if (positions.cols() != n) {
    throw std::invalid_argument("positions: " + std::to_string(positions.cols()) +
                                " nodes for a structure of " + std::to_string(n) + "; must match");
  }
  if (!positions.allFinite()) {
    throw std::invalid_argument("positions: a coordinate is not finite; all must be");
  }
  if (options.mass_scheme == MassScheme::kUniform) {
    return Eigen::VectorXd::Constant(n, options.nodal_mass);
  }
  const Problem problem = Flatten(structure, actuation);
  const int num_rods = structure.num_rods(), slots = 2 * structure.num_cables() + 1;
  std::vector<double> x(n), y(n), z(n), ex(num_rods), ey(num_rods), ez(num_rods);
  for (int i = 0; i < n; ++i) {  // in the kernel's node order
    const int node = problem.node[i];
    x[i] = positions(0, node), y[i] = positions(1, node), z[i] = positions(2, node);
  }
  for (int r = 0; r < num_rods; ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d axis =
        (positions.col(rod.node_b) - positions.col(rod.node_a)).normalized();
    ex[r] = axis.x(), ey[r] = axis.y(), ez[r] = axis.z();
  }
  NodeState state{x.data(), y.data(), z.data(), nullptr, nullptr, nullptr,
                  ex.data(), ey.data(), ez.data()};
  std::vector<double> gx(slots, 0.0), gy(slots, 0.0), gz(slots, 0.0), stiffness(slots, 0.0);
  const Scratch scratch{gx.data(), gy.data(), gz.data(), stiffness.data()};
  std::vector<double> mass(n), inv_mass(n), weight_a(num_rods), weight_b(num_rods);
  const Masses masses{mass.data(), inv_mass.data(), weight_a.data(), weight_b.data()};
  CableForceVectors<true>(MakeCableArrays(problem, state, scratch));
  UpdateMasses(problem, state, scratch, options.mass_scheme == MassScheme::kStiffness,
               0.5 * options.mass_safety_factor * options.time_step * options.time_step,
               options.nodal_mass, masses);
  Eigen::VectorXd result(n);
  for (int i = 0; i < n; ++i) result[problem.node[i]] = mass[i];
  return result;
}

}  // namespace tensegrity
