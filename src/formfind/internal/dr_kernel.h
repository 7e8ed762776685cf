// The dynamic-relaxation kernel (formfind/dynamic_relaxation.h, paper Sect. 2): the cable forces,
// the leapfrog step with the rod constraint, the stiffness-based masses and the kinetic-damping
// loop, on the flattened arrays of dr_problem.h, written once over the lanes of dr_lanes.h and
// specialised at compile time by template flags (dr_kernel_entry.h picks the specialisation).
// Everything here lies in the instruction-set namespace of dr_lanes.h, so each kernel
// translation unit (dr_relax.cc, dr_kernel_avx2.cc, dr_kernel_avx512.cc) has its own copy,
// compiled for its own instruction set. Internal to formfind; not installed.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "formfind/dynamic_relaxation.h"
#include "formfind/equilibrium.h"
#include "formfind/internal/dr_lanes.h"
#include "formfind/internal/dr_problem.h"
#include "formfind/internal/dr_relax.h"

namespace tensegrity::dr_internal {
inline namespace TENSEGRITY_DR_ISA {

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

inline CableArrays MakeCableArrays(const Problem& p, const NodeState& in, const Scratch& s) {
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
    // One cable's term of the potential energy (statics.h, PotentialEnergy), J; the terms of
    // cables 2j and 2j + 1 are added together first, then to the sum (a last odd cable alone),
    // so the sum is the same whatever the lane width.
    const V taut = MaxWithZero(stretch);
    const V term = actuation * length + Splat<V>(0.5) * k * taut * taut;
    if constexpr (V::kLanes == 1) {
      *energy += Lane(term, 0);
    } else {
      for (int lane = 0; lane < V::kLanes; lane += 2) {
        *energy += Lane(term, lane) + Lane(term, lane + 1);
      }
    }
    const V stiffness = k + scale;
    Store(v.cable_stiffness + c, stiffness), Store(v.cable_stiffness + back, stiffness);
  }
}

// The force vector g_c of every cable on its node_a at in.x (eqs. (8)-(10); −g_c on node_b):
// tension by CableTension() along the unit vector from node_a to node_b. Coincident ends carry
// no force (as CableForces). Wide::kLanes cables at a time, then narrower groups. With
// kStiffness also each cable's stiffness k_c + T_c/l_c (k_c whether taut or slack) into
// s.stiffness, and the potential energy (statics.h, PotentialEnergy) is returned.
template <bool kStiffness = false>
TENSEGRITY_DR_ALWAYS_INLINE double CableForceVectors(const CableArrays& arrays) {
  const CableArrays v = arrays;  // a local copy, which no store can change
  const int num_cables = v.num_cables;
  double energy = 0;
  auto group = [&]<class V>(int c) TENSEGRITY_DR_LAMBDA_INLINE {
    CableGroup<V, kStiffness>(v, c, &energy);
  };
  ForEachGroup(0, num_cables, group);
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
inline void UpdateMasses(const Problem& p, const NodeState& in, const Scratch& s, bool per_node,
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
// 1e-8 of 1 (there |sqrt(q) − 1| = |q − 1|/2 to within a relative 1e-8·|q − 1|/4). (Where not
// every lane is that near, the lanes compute both and keep one: the same value.)
template <class V>
TENSEGRITY_DR_ALWAYS_INLINE V RelativeLengthError(V q) {
  const V one = Splat<V>(1.0), d = Abs(q - one), near = Splat<V>(1e-8);
  if (AllLess(d, near)) return Splat<V>(0.5) * d;  // the rule after every projection
  return IfLess(d, near, Splat<V>(0.5) * d, Abs(Sqrt(q) - one));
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

inline StepArrays MakeStepArrays(const Problem& p, const NodeState& in, const NodeState& out,
                                 const Scratch& s, const Masses& masses, double dt,
                                 double half_mass) {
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
// for kProjection). Wide::kLanes rods at a time, then narrower groups, with the same values.
template <bool kPaper, bool kTrace, bool kMasses = false>
TENSEGRITY_DR_ALWAYS_INLINE StepOutcome Step(const StepArrays& arrays, const CableArrays& cables,
                                             double kick, double* rod_error,
                                             bool forces_ready = false) {
  static_assert(!(kPaper && kMasses), "the nodal-mass schemes need the projection");
  if (!forces_ready) CableForceVectors(cables);
  StepSums sums;
  sums.rod_error = MakeWorst(*rod_error);
  auto group = [&]<class V>(int r) TENSEGRITY_DR_LAMBDA_INLINE {
    RodGroup<V, kPaper, kTrace, kMasses>(arrays, r, kick, &sums);
  };
  ForEachGroup(0, arrays.num_rods, group);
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
inline void ProjectRods(const Problem& p, const NodeState& state, double* rod_error,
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
inline double RodError(const Problem& p, const NodeState& state) {
  double worst = 0;
  for (int r = 0; r < p.num_rods; ++r) {
    const int a = r, b = p.num_rods + r;
    const double ux = state.x[b] - state.x[a], uy = state.y[b] - state.y[a],
                 uz = state.z[b] - state.z[a];
    KeepWorst(std::abs(std::sqrt(ux * ux + uy * uy + uz * uz) * p.rod_inv_length[r] - 1.0), &worst);
  }
  return worst;
}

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
  const double tolerance_sq = options.residual_tolerance * options.residual_tolerance;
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

}  // namespace TENSEGRITY_DR_ISA
}  // namespace tensegrity::dr_internal
