// The batch kernel of dynamic relaxation: many equilibria of one structure at once, one per lane
// (dr_lanes.h), for RodConstraint::kProjection with MassScheme::kUniform (back-step or not, no
// trace). Structure-of-arrays [node][lane]: every load and store of a step is contiguous, and
// the loops over cables, rods and incidences are indexed by scalars (no gathers), unlike
// dr_kernel.h, whose lanes are the cables or rods of one equilibrium. Each lane keeps its own
// kinetic-damping state (restart, energy peaks, iteration count, termination); a lane whose
// equilibrium has ended is refilled with the next pending one, so the lanes stay busy.
// Every lane does the IEEE operations of dr_kernel.h's Relax in the same order, so each
// equilibrium's result (positions, iterations, peaks, residual, rod error, termination) is that
// of RelaxProblem bit for bit, whatever its lane or its neighbours. In the instruction-set
// namespace of dr_lanes.h, like dr_kernel.h. Internal to formfind; not installed.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>

#include "formfind/dynamic_relaxation.h"
#include "formfind/equilibrium.h"
#include "formfind/internal/dr_kernel.h"
#include "formfind/internal/dr_lanes.h"
#include "formfind/internal/dr_problem.h"
#include "formfind/internal/dr_relax.h"

namespace tensegrity::dr_internal {
inline namespace TENSEGRITY_DR_ISA {

// Doubles of workspace the batch kernel needs for `p` with `lanes` lanes: two lane-interleaved
// node states, the cable forces, the actuation and kick per lane, and three single-equilibrium
// states (the start, and one lane's state at a back-step).
inline std::size_t BatchWorkspaceSize(const Problem& p, int lanes) {
  const std::size_t n = p.num_nodes, rods = p.num_rods, slots = 2 * p.num_cables + 1;
  return lanes * (2 * (6 * n + 3 * rods) + 3 * slots + p.num_cables + 1) + 2 * (6 * n + 3 * rods);
}

// A node state with every array lane-interleaved: node i of lane l at [i · kLanes + l].
struct LaneState {
  double *x, *y, *z, *vx, *vy, *vz, *ex, *ey, *ez;
};

// One batch step from `in` to `out` for every lane (dr_kernel.h's Step for kProjection,
// kUniform, no trace, lane by lane): the cable force vectors at in.x into g (slot-major,
// lane-interleaved), then per rod the nodal sums, the axial reaction, the residual, the kick
// (kick[l] per lane), the kinetic energy, the position update and the projection. Raises
// *rod_error lane by lane; returns the largest squared residual and the kinetic-energy sum
// (before × m/2) lane by lane.
template <class V>
TENSEGRITY_DR_ALWAYS_INLINE void BatchStep(const Problem& p, const LaneState& in,
                                           const LaneState& out, double* gx, double* gy, double* gz,
                                           const double* actuation, const double* kick, double dt,
                                           V* rod_error, V* max_residual_sq, V* kinetic_energy) {
  constexpr int L = V::kLanes;
  const int n = p.num_nodes, num_rods = p.num_rods, num_cables = p.num_cables;
  const int* cable_a = p.cable_a.data();
  const int* cable_b = p.cable_b.data();
  const double* rest_length = p.rest_length.data();
  const double* stiffness = p.stiffness.data();
  const V zero = Splat<V>(0.0);
  for (int c = 0; c < num_cables; ++c) {  // CableGroup, one cable in every lane
    const std::size_t a = static_cast<std::size_t>(cable_a[c]) * L;
    const std::size_t b = static_cast<std::size_t>(cable_b[c]) * L;
    const V dx = Load<V>(in.x + b) - Load<V>(in.x + a);
    const V dy = Load<V>(in.y + b) - Load<V>(in.y + a);
    const V dz = Load<V>(in.z + b) - Load<V>(in.z + a);
    const V length = Sqrt(dx * dx + dy * dy + dz * dz);
    const V k = Splat<V>(stiffness[c]),
            force = Load<V>(actuation + static_cast<std::size_t>(c) * L);
    const V stretch = length - Splat<V>(rest_length[c]);
    const V tension = force + IfPositive(stretch, k * stretch);
    const V scale = IfPositive(length, tension / length);
    const V fx = scale * dx, fy = scale * dy, fz = scale * dz;
    const std::size_t front = static_cast<std::size_t>(c) * L;
    const std::size_t back = static_cast<std::size_t>(num_cables + c) * L;
    Store(gx + front, fx), Store(gx + back, zero - fx);
    Store(gy + front, fy), Store(gy + back, zero - fy);
    Store(gz + front, fz), Store(gz + back, zero - fz);
  }
  const V one = Splat<V>(1.0), half = Splat<V>(0.5), step = Splat<V>(dt);
  const V kicks = Load<V>(kick);
  V worst = zero, energy_sum = zero, error = *rod_error;
  const int* incidence = p.incidence.data();
  for (int r = 0; r < num_rods; ++r) {  // RodGroup, one rod in every lane
    const int a = r, b = num_rods + r;
    V fax = zero, fay = zero, faz = zero, fbx = zero, fby = zero, fbz = zero;
    for (int k = 0; k < p.max_degree; k += 2) {
      const int* row = incidence + static_cast<std::size_t>(k) * n;
      const std::size_t a0 = static_cast<std::size_t>(row[a]) * L;
      const std::size_t a1 = static_cast<std::size_t>(row[n + a]) * L;
      const std::size_t b0 = static_cast<std::size_t>(row[b]) * L;
      const std::size_t b1 = static_cast<std::size_t>(row[n + b]) * L;
      fax = fax + (Load<V>(gx + a0) + Load<V>(gx + a1));
      fay = fay + (Load<V>(gy + a0) + Load<V>(gy + a1));
      faz = faz + (Load<V>(gz + a0) + Load<V>(gz + a1));
      fbx = fbx + (Load<V>(gx + b0) + Load<V>(gx + b1));
      fby = fby + (Load<V>(gy + b0) + Load<V>(gy + b1));
      fbz = fbz + (Load<V>(gz + b0) + Load<V>(gz + b1));
    }
    const std::size_t ia = static_cast<std::size_t>(a) * L, ib = static_cast<std::size_t>(b) * L;
    const std::size_t ir = static_cast<std::size_t>(r) * L;
    const V inv_length = Splat<V>(p.rod_inv_length[r]);
    V ex = Load<V>(in.ex + ir), ey = Load<V>(in.ey + ir), ez = Load<V>(in.ez + ir);
    const V compression = half * ((fax - fbx) * ex + (fay - fby) * ey + (faz - fbz) * ez);
    fax = fax - compression * ex, fay = fay - compression * ey, faz = faz - compression * ez;
    fbx = fbx + compression * ex, fby = fby + compression * ey, fbz = fbz + compression * ez;
    const V residual_a = fax * fax + fay * fay + faz * faz;
    const V residual_b = fbx * fbx + fby * fby + fbz * fbz;
    worst = Larger(Larger(worst, residual_a), residual_b);
    V vax = Load<V>(in.vx + ia), vay = Load<V>(in.vy + ia), vaz = Load<V>(in.vz + ia);
    V vbx = Load<V>(in.vx + ib), vby = Load<V>(in.vy + ib), vbz = Load<V>(in.vz + ib);
    vax = vax + kicks * fax, vay = vay + kicks * fay, vaz = vaz + kicks * faz;
    vbx = vbx + kicks * fbx, vby = vby + kicks * fby, vbz = vbz + kicks * fbz;
    energy_sum = energy_sum + KineticTerms<false>(vax, vay, vaz, vbx, vby, vbz, zero, zero);
    V xa = Load<V>(in.x + ia) + step * vax, ya = Load<V>(in.y + ia) + step * vay,
      za = Load<V>(in.z + ia) + step * vaz;
    V xb = Load<V>(in.x + ib) + step * vbx, yb = Load<V>(in.y + ib) + step * vby,
      zb = Load<V>(in.z + ib) + step * vbz;
    const V ux = xb - xa, uy = yb - ya, uz = zb - za;
    const V inv = one / Sqrt(ux * ux + uy * uy + uz * uz);
    ex = ux * inv, ey = uy * inv, ez = uz * inv;
    Store(out.ex + ir, ex), Store(out.ey + ir, ey), Store(out.ez + ir, ez);
    const V h = Splat<V>(p.rod_half_length[r]);
    const V mx = half * (xa + xb), my = half * (ya + yb), mz = half * (za + zb);
    xa = mx - h * ex, ya = my - h * ey, za = mz - h * ez;
    xb = mx + h * ex, yb = my + h * ey, zb = mz + h * ez;
    const V half_axial = half * ((vbx - vax) * ex + (vby - vay) * ey + (vbz - vaz) * ez);
    vax = vax + half_axial * ex, vay = vay + half_axial * ey, vaz = vaz + half_axial * ez;
    vbx = vbx - half_axial * ex, vby = vby - half_axial * ey, vbz = vbz - half_axial * ez;
    const V qx = xb - xa, qy = yb - ya, qz = zb - za;
    error =
        Larger(error, RelativeLengthError((qx * qx + qy * qy + qz * qz) * inv_length * inv_length));
    Store(out.x + ia, xa), Store(out.y + ia, ya), Store(out.z + ia, za);
    Store(out.x + ib, xb), Store(out.y + ib, yb), Store(out.z + ib, zb);
    Store(out.vx + ia, vax), Store(out.vy + ia, vay), Store(out.vz + ia, vaz);
    Store(out.vx + ib, vbx), Store(out.vy + ib, vby), Store(out.vz + ib, vbz);
  }
  *rod_error = error, *max_residual_sq = worst, *kinetic_energy = energy_sum;
}

// Relaxes job.count equilibria (BatchJob, dr_relax.h) of `p` with `options` (kProjection,
// kUniform; back_step as kBackStep) under `control`, V::kLanes at a time. Each equilibrium's
// outcome and final positions are those of Relax<false, kBackStep, false, false> on it alone.
template <class V, bool kBackStep>
void RelaxBatch(const Problem& p, const DynamicRelaxationOptions& options,
                const SolveControl& control, const BatchJob& job) {
  constexpr int L = V::kLanes;
  const int n = p.num_nodes, num_rods = p.num_rods, num_cables = p.num_cables;
  const int slots = 2 * num_cables + 1;
  double* next = job.workspace;
  auto take = [&next](std::size_t count) {
    double* block = next;
    next += count;
    return block;
  };
  const std::size_t nl = static_cast<std::size_t>(n) * L,
                    rl = static_cast<std::size_t>(num_rods) * L;
  LaneState state[2];
  for (LaneState& s : state) {
    s.x = take(nl), s.y = take(nl), s.z = take(nl), s.vx = take(nl), s.vy = take(nl);
    s.vz = take(nl), s.ex = take(rl), s.ey = take(rl), s.ez = take(rl);
  }
  const std::size_t sl = static_cast<std::size_t>(slots) * L;
  double* gx = take(sl);
  double* gy = take(sl);
  double* gz = take(sl);
  double* actuation = take(static_cast<std::size_t>(num_cables) * L);
  double* kick_of_lane = take(L);
  // Single-equilibrium states: the start as Relax prepares it, and one lane's at a back-step.
  NodeState single[2];
  for (NodeState& s : single) {
    s.x = take(n), s.y = take(n), s.z = take(n), s.vx = take(n), s.vy = take(n), s.vz = take(n);
    s.ex = take(num_rods), s.ey = take(num_rods), s.ez = take(num_rods);
  }
  const NodeState& start = single[0];
  const NodeState& lone = single[1];
  for (int i = 0; i < n; ++i) {
    start.x[i] = job.start[i], start.y[i] = job.start[n + i], start.z[i] = job.start[2 * n + i];
  }
  double start_rod_error = RodError(p, start);
  ProjectRods(p, start, &start_rod_error);  // the axes, as Relax does for kProjection

  const double dt = options.time_step;
  const double kick = dt / options.nodal_mass;
  const double half_mass = 0.5 * options.nodal_mass;
  const double tolerance_sq = options.residual_tolerance * options.residual_tolerance;

  // Each lane's kinetic-damping state (Relax's locals).
  int item[L];  // the equilibrium in the lane, −1 for none
  int iteration[L], steps_since_restart[L], energy_peaks[L];
  bool restart[L];
  double ke_previous[L], ke_before_previous[L], rod_error[L];
  int pending = 0;
  // Puts the next pending equilibrium (or, when none is left, an idle copy of the start without
  // actuation, which stays put) into lane l of state s.
  auto fill = [&](int l, const LaneState& s) {
    const double* forces = pending < job.count ? job.actuations[pending] : nullptr;
    item[l] = forces ? pending++ : -1;
    for (int i = 0; i < n; ++i) {
      const std::size_t j = static_cast<std::size_t>(i) * L + l;
      s.x[j] = start.x[i], s.y[j] = start.y[i], s.z[j] = start.z[i];
      s.vx[j] = 0.0, s.vy[j] = 0.0, s.vz[j] = 0.0;
    }
    for (int r = 0; r < num_rods; ++r) {
      const std::size_t j = static_cast<std::size_t>(r) * L + l;
      s.ex[j] = start.ex[r], s.ey[j] = start.ey[r], s.ez[j] = start.ez[r];
    }
    for (int c = 0; c < num_cables; ++c) {
      actuation[static_cast<std::size_t>(c) * L + l] = forces ? forces[c] : 0.0;
    }
    iteration[l] = 0, steps_since_restart[l] = 0, energy_peaks[l] = 0;
    restart[l] = true;
    ke_previous[l] = ke_before_previous[l] = 0;
    rod_error[l] = start_rod_error;
    kick_of_lane[l] = 0.5 * kick;
  };
  for (int l = 0; l < L; ++l) fill(l, state[0]);
  int current = 0;
  for (int active = L; active > 0;) {
    const LaneState& in = state[current];
    const LaneState& out = state[1 - current];
    V error = Load<V>(rod_error), worst_v, energy_v;
    BatchStep<V>(p, in, out, gx, gy, gz, actuation, kick_of_lane, dt, &error, &worst_v, &energy_v);
    Store(rod_error, error);
    double worst[L], energy[L];
    Store(worst, worst_v), Store(energy, energy_v);
    active = 0;
    for (int l = 0; l < L; ++l) {
      if (item[l] < 0) continue;
      const double max_residual_sq = worst[l];
      const double kinetic_energy = energy[l] * half_mass;
      EquilibriumTermination termination = EquilibriumTermination::kFailed;
      bool ended = true;
      if (max_residual_sq < tolerance_sq) {
        termination = EquilibriumTermination::kConverged;
      } else if (!(max_residual_sq <= std::numeric_limits<double>::max()) ||
                 !std::isfinite(kinetic_energy)) {
        termination = EquilibriumTermination::kDiverged;
      } else if (iteration[l] == options.max_iterations) {
        termination = EquilibriumTermination::kMaxIterations;
      } else if (iteration[l] % 64 == 63 && control.TimeUp()) {
        termination = EquilibriumTermination::kTimeLimit;
      } else {
        ended = false;
      }
      if (ended) {
        Outcome& outcome = job.outcomes[item[l]];
        outcome.termination = termination;
        outcome.iterations = iteration[l];
        outcome.energy_peaks = energy_peaks[l];
        outcome.residual = std::sqrt(max_residual_sq);
        outcome.max_rod_error = rod_error[l];
        double* positions = job.positions + static_cast<std::size_t>(item[l]) * 3 * n;
        for (int i = 0; i < n; ++i) {
          const std::size_t j = static_cast<std::size_t>(i) * L + l;
          positions[i] = in.x[j], positions[n + i] = in.y[j], positions[2 * n + i] = in.z[j];
        }
        fill(l, out);  // the lane's next equilibrium starts from `out`, the next step's input
      } else if (!restart[l] && kinetic_energy < ke_previous[l]) {
        // Kinetic-energy peak: the step is discarded; the lane restarts from its input (or the
        // back-stepped input) with every velocity zero, placed in `out`.
        ++energy_peaks[l];
        if constexpr (kBackStep) {
          double delta = 0;
          if (steps_since_restart[l] >= 2) {
            const double curvature = ke_before_previous[l] - 2 * ke_previous[l] + kinetic_energy;
            if (curvature < 0) {
              delta = std::clamp(0.5 * dt * (ke_before_previous[l] - kinetic_energy) / curvature,
                                 -0.5 * dt, 0.5 * dt);
            }
          }
          const double back = delta - 0.5 * dt;
          for (int i = 0; i < n; ++i) {
            const std::size_t j = static_cast<std::size_t>(i) * L + l;
            lone.x[i] = in.x[j] + back * in.vx[j];
            lone.y[i] = in.y[j] + back * in.vy[j];
            lone.z[i] = in.z[j] + back * in.vz[j];
          }
          ProjectRods(p, lone, &rod_error[l]);
          for (int i = 0; i < n; ++i) {
            const std::size_t j = static_cast<std::size_t>(i) * L + l;
            out.x[j] = lone.x[i], out.y[j] = lone.y[i], out.z[j] = lone.z[i];
          }
          for (int r = 0; r < num_rods; ++r) {
            const std::size_t j = static_cast<std::size_t>(r) * L + l;
            out.ex[j] = lone.ex[r], out.ey[j] = lone.ey[r], out.ez[j] = lone.ez[r];
          }
        } else {
          for (int i = 0; i < n; ++i) {
            const std::size_t j = static_cast<std::size_t>(i) * L + l;
            out.x[j] = in.x[j], out.y[j] = in.y[j], out.z[j] = in.z[j];
          }
          for (int r = 0; r < num_rods; ++r) {
            const std::size_t j = static_cast<std::size_t>(r) * L + l;
            out.ex[j] = in.ex[j], out.ey[j] = in.ey[j], out.ez[j] = in.ez[j];
          }
        }
        for (int i = 0; i < n; ++i) {
          const std::size_t j = static_cast<std::size_t>(i) * L + l;
          out.vx[j] = 0.0, out.vy[j] = 0.0, out.vz[j] = 0.0;
        }
        restart[l] = true;
        ke_previous[l] = ke_before_previous[l] = 0;
        steps_since_restart[l] = 0;
        ++iteration[l];
        kick_of_lane[l] = 0.5 * kick;
      } else {
        restart[l] = false;
        ke_before_previous[l] = ke_previous[l];
        ke_previous[l] = kinetic_energy;
        ++steps_since_restart[l];
        ++iteration[l];
        kick_of_lane[l] = kick;
      }
      active += item[l] >= 0;
    }
    current = 1 - current;
  }
}

// The batch kernel for `options` (BatchKernelHandles(options) must hold).
inline void RelaxBatchWithOptions(const Problem& p, const DynamicRelaxationOptions& options,
                                  const SolveControl& control, const BatchJob& job) {
  if (options.back_step) {
    RelaxBatch<Wide, true>(p, options, control, job);
  } else {
    RelaxBatch<Wide, false>(p, options, control, job);
  }
}

}  // namespace TENSEGRITY_DR_ISA
}  // namespace tensegrity::dr_internal
