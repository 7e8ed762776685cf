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

// The structure flattened for the inner loop, as structure-of-arrays with precomputed indices.
// Every node lies on exactly one rod (Structure guarantees it), so a loop over the rods visits
// every node exactly once: the rod loop gathers each node's cable forces, applies the rod's
// reaction and integrates both end nodes, without scattering into shared accumulators.
struct Problem {
  int num_nodes = 0;
  std::vector<Cable> cables;
  std::vector<int> cable_a, cable_b;
  std::vector<double> actuation;  // N, one per cable
  // The cable forces at each node (CSR): entries incidence_offset[i] .. incidence_offset[i + 1] − 1
  // index the signed cable force vectors of Scratch (c: cable c's force on its node_a;
  // #cables + c: on its node_b). Each node's list is padded to an even length with the index
  // 2·#cables of a slot that is always zero, so the gather goes two at a time.
  std::vector<int> incidence_offset, incidence;
  std::vector<int> rod_a, rod_b;
  std::vector<double> rod_inv_length, rod_half_length;
};

Problem Flatten(const Structure& structure, const Eigen::VectorXd& actuation) {
  Problem p;
  p.num_nodes = structure.num_nodes();
  const int num_cables = structure.num_cables();
  p.cables = structure.cables();
  p.actuation.assign(actuation.data(), actuation.data() + num_cables);
  std::vector<int> degree(p.num_nodes, 0);
  for (const Cable& cable : p.cables) {
    p.cable_a.push_back(cable.node_a);
    p.cable_b.push_back(cable.node_b);
    ++degree[cable.node_a];
    ++degree[cable.node_b];
  }
  p.incidence_offset.assign(p.num_nodes + 1, 0);
  for (int i = 0; i < p.num_nodes; ++i) {
    p.incidence_offset[i + 1] = p.incidence_offset[i] + degree[i] + degree[i] % 2;
  }
  p.incidence.assign(p.incidence_offset.back(), 2 * num_cables);
  std::vector<int> fill(p.incidence_offset.begin(), p.incidence_offset.end() - 1);
  for (int c = 0; c < num_cables; ++c) {
    p.incidence[fill[p.cable_a[c]]++] = c;
    p.incidence[fill[p.cable_b[c]]++] = num_cables + c;
  }
  for (const Rod& rod : structure.rods()) {
    p.rod_a.push_back(rod.node_a);
    p.rod_b.push_back(rod.node_b);
    p.rod_inv_length.push_back(1.0 / rod.length);
    p.rod_half_length.push_back(0.5 * rod.length);
  }
  return p;
}

// Node positions and velocities, one array per coordinate (contiguous, #nodes each), and for
// kProjection the rods' unit axes at these positions (#rods each, from node_a to node_b).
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

// One cable's term of the potential energy (statics.h, PotentialEnergy), J.
inline double CableEnergy(const Cable& cable, double length, double actuation) {
  const double stretch = std::max(length - cable.rest_length, 0.0);
  return actuation * length + 0.5 * cable.stiffness * stretch * stretch;
}

// The force vector g_c of every cable on its node_a at in.x (eqs. (8)-(10); −g_c on node_b):
// tension by CableTension() along the unit vector from node_a to node_b. Coincident ends carry
// no force (as CableForces). The square roots and divisions, the loop's bottleneck, go two
// cables at a time where SSE2 is available (every x86-64). With kStiffness also each cable's
// stiffness k_c + T_c/l_c (k_c whether taut or slack) into s.stiffness.
template <bool kStiffness = false>
inline double CableForceVectors(const Problem& p, const NodeState& in, const Scratch& s) {
  const int num_cables = static_cast<int>(p.cables.size());
  double energy = 0;
  int c = 0;
#if defined(__SSE2__)
  const __m128d zero = _mm_setzero_pd();
  for (; c + 1 < num_cables; c += 2) {
    const int a0 = p.cable_a[c], b0 = p.cable_b[c], a1 = p.cable_a[c + 1], b1 = p.cable_b[c + 1];
    const __m128d dx = _mm_set_pd(in.x[b1] - in.x[a1], in.x[b0] - in.x[a0]);
    const __m128d dy = _mm_set_pd(in.y[b1] - in.y[a1], in.y[b0] - in.y[a0]);
    const __m128d dz = _mm_set_pd(in.z[b1] - in.z[a1], in.z[b0] - in.z[a0]);
    const __m128d length = _mm_sqrt_pd(
        _mm_add_pd(_mm_add_pd(_mm_mul_pd(dx, dx), _mm_mul_pd(dy, dy)), _mm_mul_pd(dz, dz)));
    const double length0 = _mm_cvtsd_f64(length);
    const double length1 = _mm_cvtsd_f64(_mm_unpackhi_pd(length, length));
    const __m128d tension = _mm_set_pd(CableTension(p.cables[c + 1], length1, p.actuation[c + 1]),
                                       CableTension(p.cables[c], length0, p.actuation[c]));
    const __m128d scale = _mm_and_pd(_mm_div_pd(tension, length), _mm_cmpgt_pd(length, zero));
    const __m128d gx = _mm_mul_pd(scale, dx), gy = _mm_mul_pd(scale, dy),
                  gz = _mm_mul_pd(scale, dz);
    _mm_storeu_pd(s.gx + c, gx), _mm_storeu_pd(s.gx + num_cables + c, _mm_sub_pd(zero, gx));
    _mm_storeu_pd(s.gy + c, gy), _mm_storeu_pd(s.gy + num_cables + c, _mm_sub_pd(zero, gy));
    _mm_storeu_pd(s.gz + c, gz), _mm_storeu_pd(s.gz + num_cables + c, _mm_sub_pd(zero, gz));
    if constexpr (kStiffness) {
      energy += CableEnergy(p.cables[c], length0, p.actuation[c]) +
                CableEnergy(p.cables[c + 1], length1, p.actuation[c + 1]);
      const __m128d stiffness =
          _mm_add_pd(_mm_set_pd(p.cables[c + 1].stiffness, p.cables[c].stiffness), scale);
      _mm_storeu_pd(s.stiffness + c, stiffness);
      _mm_storeu_pd(s.stiffness + num_cables + c, stiffness);
    }
  }
#endif
  for (; c < num_cables; ++c) {
    const int a = p.cable_a[c], b = p.cable_b[c];
    const double dx = in.x[b] - in.x[a], dy = in.y[b] - in.y[a], dz = in.z[b] - in.z[a];
    const double length = std::sqrt(dx * dx + dy * dy + dz * dz);
    const double scale =
        length > 0 ? CableTension(p.cables[c], length, p.actuation[c]) / length : 0.0;
    s.gx[c] = scale * dx, s.gy[c] = scale * dy, s.gz[c] = scale * dz;
    s.gx[num_cables + c] = -s.gx[c], s.gy[num_cables + c] = -s.gy[c];
    s.gz[num_cables + c] = -s.gz[c];
    if constexpr (kStiffness) {
      energy += CableEnergy(p.cables[c], length, p.actuation[c]);
      s.stiffness[c] = s.stiffness[num_cables + c] = p.cables[c].stiffness + scale;
    }
  }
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
  const int num_rods = static_cast<int>(p.rod_a.size());
  const int* offset = p.incidence_offset.data();
  const int* incident = p.incidence.data();
  double largest = 0;
  for (int r = 0; r < num_rods; ++r) {
    const int a = p.rod_a[r], b = p.rod_b[r];
    double fax = 0, fay = 0, faz = 0, fbx = 0, fby = 0, fbz = 0, sa = 0, sb = 0;
    for (int k = offset[a]; k < offset[a + 1]; k += 2) {
      const int i = incident[k], j = incident[k + 1];
      fax += s.gx[i] + s.gx[j], fay += s.gy[i] + s.gy[j], faz += s.gz[i] + s.gz[j];
      sa += s.stiffness[i] + s.stiffness[j];
    }
    for (int k = offset[b]; k < offset[b + 1]; k += 2) {
      const int i = incident[k], j = incident[k + 1];
      fbx += s.gx[i] + s.gx[j], fby += s.gy[i] + s.gy[j], fbz += s.gz[i] + s.gz[j];
      sb += s.stiffness[i] + s.stiffness[j];
    }
    const double ex = in.ex[r], ey = in.ey[r], ez = in.ez[r];
    const double compression = 0.5 * ((fax - fbx) * ex + (fay - fby) * ey + (faz - fbz) * ez);
    const double rod = std::abs(compression) * p.rod_inv_length[r];
    m.mass[a] = factor * (sa + rod), m.mass[b] = factor * (sb + rod);
    KeepWorst(std::max(m.mass[a], m.mass[b]), &largest);
  }
  const int n = p.num_nodes;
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
    const double ma = m.mass[p.rod_a[r]], mb = m.mass[p.rod_b[r]];
    const double inv_total = 1.0 / (ma + mb);
    m.weight_a[r] = ma * inv_total, m.weight_b[r] = mb * inv_total;
  }
}

// |sqrt(q) − 1| for a squared relative length q, without the square root when q is within
// 1e-8 of 1 (there |sqrt(q) − 1| = |q − 1|/2 to within a relative 1e-8·|q − 1|/4).
inline double RelativeLengthError(double q) {
  const double d = q - 1.0;
  return std::abs(d) < 1e-8 ? 0.5 * std::abs(d) : std::abs(std::sqrt(q) - 1.0);
}

struct StepOutcome {
  double max_residual_sq = 0;       // largest squared residual nodal force at the step's start, N²
  double kinetic_energy = 0;        // eq. (6) of the updated velocities (before the projection), J
  double kinetic_energy_after = 0;  // the same after the projection (kTrace only)
  double force_sum = 0;             // Σ_i |F_i| at the step's start (kTrace only), N
};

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
// for kProjection).
template <bool kPaper, bool kTrace, bool kMasses = false>
StepOutcome Step(const Problem& p, const NodeState& in, const NodeState& out, const Scratch& s,
                 double kick, double dt, double half_mass, double* rod_error,
                 const Masses* masses = nullptr, bool forces_ready = false) {
  static_assert(!(kPaper && kMasses), "the nodal-mass schemes need the projection");
  if (!forces_ready) CableForceVectors(p, in, s);
  StepOutcome result;
  double worst = *rod_error;
  const int num_rods = static_cast<int>(p.rod_a.size());
  const int* offset = p.incidence_offset.data();
  const int* incident = p.incidence.data();
  for (int r = 0; r < num_rods; ++r) {
    const int a = p.rod_a[r], b = p.rod_b[r];
    double fax = 0, fay = 0, faz = 0, fbx = 0, fby = 0, fbz = 0;
    for (int k = offset[a]; k < offset[a + 1]; k += 2) {
      const int i = incident[k], j = incident[k + 1];
      fax += s.gx[i] + s.gx[j], fay += s.gy[i] + s.gy[j], faz += s.gz[i] + s.gz[j];
    }
    for (int k = offset[b]; k < offset[b + 1]; k += 2) {
      const int i = incident[k], j = incident[k + 1];
      fbx += s.gx[i] + s.gx[j], fby += s.gy[i] + s.gy[j], fbz += s.gz[i] + s.gz[j];
    }
    double ex, ey, ez;
    if constexpr (kPaper) {
      const double ux = in.x[b] - in.x[a], uy = in.y[b] - in.y[a], uz = in.z[b] - in.z[a];
      const double length = std::sqrt(ux * ux + uy * uy + uz * uz);
      KeepWorst(std::abs(length * p.rod_inv_length[r] - 1.0), &worst);
      const double inv = 1.0 / length;
      ex = ux * inv, ey = uy * inv, ez = uz * inv;
    } else {
      ex = in.ex[r], ey = in.ey[r], ez = in.ez[r];
    }
    // Compression C = ((F_a − F_b)·e)/2: −C e on a, +C e on b leaves the residual.
    const double compression = 0.5 * ((fax - fbx) * ex + (fay - fby) * ey + (faz - fbz) * ez);
    fax -= compression * ex, fay -= compression * ey, faz -= compression * ez;
    fbx += compression * ex, fby += compression * ey, fbz += compression * ez;
    KeepWorst(fax * fax + fay * fay + faz * faz, &result.max_residual_sq);
    KeepWorst(fbx * fbx + fby * fby + fbz * fbz, &result.max_residual_sq);
    double kick_a = kick, kick_b = kick, weight_a = 0.5, weight_b = 0.5, mass_a = 0, mass_b = 0;
    if constexpr (kMasses) {
      mass_a = masses->mass[a], mass_b = masses->mass[b];
      kick_a = kick * masses->inv_mass[a], kick_b = kick * masses->inv_mass[b];
      weight_a = masses->weight_a[r], weight_b = masses->weight_b[r];
      // The residuals have equal axial parts P/2, P = (F_a + F_b)·e. The reaction that gives
      // both ends the same axial acceleration P/(m_a + m_b) leaves w_a P on a and w_b P on b:
      // the residual's plus (w_a − w_b) P/2 on a, minus that on b.
      const double shift = (weight_a - weight_b) * 0.5 *
                           ((fax + fbx) * ex + (fay + fby) * ey + (faz + fbz) * ez);
      fax += shift * ex, fay += shift * ey, faz += shift * ez;
      fbx -= shift * ex, fby -= shift * ey, fbz -= shift * ez;
    }
    double vax = in.vx[a], vay = in.vy[a], vaz = in.vz[a];
    double vbx = in.vx[b], vby = in.vy[b], vbz = in.vz[b];
    if constexpr (kPaper) {
      const double wx = vbx - vax, wy = vby - vay, wz = vbz - vaz;
      const double axial = wx * ex + wy * ey + wz * ez;
      const double perpendicular_sq = std::max(wx * wx + wy * wy + wz * wz - axial * axial, 0.0);
      // The rod pulls its ends together with the centripetal force of their relative rotation.
      const double centripetal = half_mass * perpendicular_sq * p.rod_inv_length[r];
      fax += centripetal * ex, fay += centripetal * ey, faz += centripetal * ez;
      fbx -= centripetal * ex, fby -= centripetal * ey, fbz -= centripetal * ez;
    }
    if constexpr (kTrace) {
      result.force_sum += std::sqrt(fax * fax + fay * fay + faz * faz) +
                          std::sqrt(fbx * fbx + fby * fby + fbz * fbz);
    }
    vax += kick_a * fax, vay += kick_a * fay, vaz += kick_a * faz;
    vbx += kick_b * fbx, vby += kick_b * fby, vbz += kick_b * fbz;
    if constexpr (kMasses) {
      result.kinetic_energy += mass_a * (vax * vax + vay * vay + vaz * vaz) +
                               mass_b * (vbx * vbx + vby * vby + vbz * vbz);
    } else {
      result.kinetic_energy +=
          vax * vax + vay * vay + vaz * vaz + vbx * vbx + vby * vby + vbz * vbz;
    }
    double xa = in.x[a] + dt * vax, ya = in.y[a] + dt * vay, za = in.z[a] + dt * vaz;
    double xb = in.x[b] + dt * vbx, yb = in.y[b] + dt * vby, zb = in.z[b] + dt * vbz;
    if constexpr (!kPaper) {
      // Both ends about the centre of mass (the midpoint for equal masses) onto the rod length;
      // no relative axial velocity along the new axis, momentum kept.
      const double ux = xb - xa, uy = yb - ya, uz = zb - za;
      const double inv = 1.0 / std::sqrt(ux * ux + uy * uy + uz * uz);
      ex = ux * inv, ey = uy * inv, ez = uz * inv;
      if constexpr (kMasses) {
        const double length = 2.0 * p.rod_half_length[r];
        const double ha = weight_b * length, hb = weight_a * length;
        const double mx = weight_a * xa + weight_b * xb, my = weight_a * ya + weight_b * yb,
                     mz = weight_a * za + weight_b * zb;
        xa = mx - ha * ex, ya = my - ha * ey, za = mz - ha * ez;
        xb = mx + hb * ex, yb = my + hb * ey, zb = mz + hb * ez;
        out.ex[r] = ex, out.ey[r] = ey, out.ez[r] = ez;
        const double axial = (vbx - vax) * ex + (vby - vay) * ey + (vbz - vaz) * ez;
        const double da = weight_b * axial, db = weight_a * axial;
        vax += da * ex, vay += da * ey, vaz += da * ez;
        vbx -= db * ex, vby -= db * ey, vbz -= db * ez;
      } else {
        const double h = p.rod_half_length[r];
        const double mx = 0.5 * (xa + xb), my = 0.5 * (ya + yb), mz = 0.5 * (za + zb);
        xa = mx - h * ex, ya = my - h * ey, za = mz - h * ez;
        xb = mx + h * ex, yb = my + h * ey, zb = mz + h * ez;
        out.ex[r] = ex, out.ey[r] = ey, out.ez[r] = ez;
        const double half_axial = 0.5 * ((vbx - vax) * ex + (vby - vay) * ey + (vbz - vaz) * ez);
        vax += half_axial * ex, vay += half_axial * ey, vaz += half_axial * ez;
        vbx -= half_axial * ex, vby -= half_axial * ey, vbz -= half_axial * ez;
      }
      const double qx = xb - xa, qy = yb - ya, qz = zb - za;
      KeepWorst(RelativeLengthError((qx * qx + qy * qy + qz * qz) * p.rod_inv_length[r] *
                                    p.rod_inv_length[r]),
                &worst);
      if constexpr (kTrace) {
        if constexpr (kMasses) {
          result.kinetic_energy_after += mass_a * (vax * vax + vay * vay + vaz * vaz) +
                                         mass_b * (vbx * vbx + vby * vby + vbz * vbz);
        } else {
          result.kinetic_energy_after +=
              vax * vax + vay * vay + vaz * vaz + vbx * vbx + vby * vby + vbz * vbz;
        }
      }
    }
    out.x[a] = xa, out.y[a] = ya, out.z[a] = za, out.x[b] = xb, out.y[b] = yb, out.z[b] = zb;
    out.vx[a] = vax, out.vy[a] = vay, out.vz[a] = vaz;
    out.vx[b] = vbx, out.vy[b] = vby, out.vz[b] = vbz;
  }
  const double ke_scale = kMasses ? 0.5 : half_mass;
  result.kinetic_energy *= ke_scale;
  if constexpr (kPaper) {
    result.kinetic_energy_after = result.kinetic_energy;
  } else {
    result.kinetic_energy_after *= ke_scale;
  }
  *rod_error = worst;
  return result;
}

// Projects the rods of `state` onto their lengths (positions only), stores their unit axes in
// `state`, and raises *rod_error to the worst relative rod-length error after the projection.
// The ends move about the rod's midpoint, or with `masses` about its centre of mass.
void ProjectRods(const Problem& p, const NodeState& state, double* rod_error,
                 const Masses* masses = nullptr) {
  for (std::size_t r = 0; r < p.rod_a.size(); ++r) {
    const int a = p.rod_a[r], b = p.rod_b[r];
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
  for (std::size_t r = 0; r < p.rod_a.size(); ++r) {
    const int a = p.rod_a[r], b = p.rod_b[r];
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
  for (int iteration = 0;; ++iteration) {
    NodeState& in = state[current];
    bool forces_ready = false;
    if constexpr (kMasses) {
      if (restart) {
        const double energy = CableForceVectors<true>(p, in, scratch);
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
    const StepOutcome step = Step<kPaper, kTrace, kMasses>(
        p, in, state[1 - current], scratch, restart ? 0.5 * kick : kick, dt, half_mass,
        &out.max_rod_error, &masses, forces_ready);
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
  for (int i = 0; i < n; ++i) {
    state[0].x[i] = start(0, i), state[0].y[i] = start(1, i), state[0].z[i] = start(2, i);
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
      result.positions.col(i) << final_state.x[i], final_state.y[i], final_state.z[i];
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
  for (int i = 0; i < n; ++i) {
    x[i] = positions(0, i), y[i] = positions(1, i), z[i] = positions(2, i);
  }
  for (int r = 0; r < num_rods; ++r) {
    const Eigen::Vector3d axis =
        (positions.col(problem.rod_b[r]) - positions.col(problem.rod_a[r])).normalized();
    ex[r] = axis.x(), ey[r] = axis.y(), ez[r] = axis.z();
  }
  NodeState state{x.data(), y.data(), z.data(), nullptr, nullptr, nullptr,
                  ex.data(), ey.data(), ez.data()};
  std::vector<double> gx(slots, 0.0), gy(slots, 0.0), gz(slots, 0.0), stiffness(slots, 0.0);
  const Scratch scratch{gx.data(), gy.data(), gz.data(), stiffness.data()};
  Eigen::VectorXd mass(n), inv_mass(n);
  std::vector<double> weight_a(num_rods), weight_b(num_rods);
  const Masses masses{mass.data(), inv_mass.data(), weight_a.data(), weight_b.data()};
  CableForceVectors<true>(problem, state, scratch);
  UpdateMasses(problem, state, scratch, options.mass_scheme == MassScheme::kStiffness,
               0.5 * options.mass_safety_factor * options.time_step * options.time_step,
               options.nodal_mass, masses);
  return mass;
}

}  // namespace tensegrity
