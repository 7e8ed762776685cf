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
struct Scratch {
  double *gx, *gy, *gz;
};

// Keeps the larger of `worst` and `value`, letting NaN through so that it cannot hide.
inline void KeepWorst(double value, double* worst) {
  if (!(value <= *worst)) *worst = value;
}

// The force vector g_c of every cable on its node_a at in.x (eqs. (8)-(10); −g_c on node_b):
// tension by CableTension() along the unit vector from node_a to node_b. Coincident ends carry
// no force (as CableForces). The square roots and divisions, the loop's bottleneck, go two
// cables at a time where SSE2 is available (every x86-64).
inline void CableForceVectors(const Problem& p, const NodeState& in, const Scratch& s) {
  const int num_cables = static_cast<int>(p.cables.size());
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
//  - the cable forces F^s + F^a at in.x (eqs. (8)-(10), through CableTension());
//  - per rod, the axial reaction that balances its two ends (statics.h, RodCompressions) — the
//    convergence measure's reaction, whose residual is reported — and for kPaper eq. (12)'s
//    centripetal term −(m/2)|v_⊥|²/R0 (see RodConstraint::kPaper in the header);
//  - the velocity update v += kick·F (eq. (3); kick = Δt/m, or Δt/(2m) for eq. (5)) and the
//    position update x += Δt v (eq. (4));
//  - for kProjection, the rod constraint on the new positions and velocities.
// Raises *rod_error to the worst relative rod-length error seen (at in.x for kPaper, at out.x
// for kProjection).
template <bool kPaper, bool kTrace>
StepOutcome Step(const Problem& p, const NodeState& in, const NodeState& out, const Scratch& s,
                 double kick, double dt, double half_mass, double* rod_error) {
  CableForceVectors(p, in, s);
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
    vax += kick * fax, vay += kick * fay, vaz += kick * faz;
    vbx += kick * fbx, vby += kick * fby, vbz += kick * fbz;
    result.kinetic_energy += vax * vax + vay * vay + vaz * vaz + vbx * vbx + vby * vby + vbz * vbz;
    double xa = in.x[a] + dt * vax, ya = in.y[a] + dt * vay, za = in.z[a] + dt * vaz;
    double xb = in.x[b] + dt * vbx, yb = in.y[b] + dt * vby, zb = in.z[b] + dt * vbz;
    if constexpr (!kPaper) {
      // Both ends symmetrically about the midpoint onto the rod length; no relative axial
      // velocity along the new axis.
      const double ux = xb - xa, uy = yb - ya, uz = zb - za;
      const double inv = 1.0 / std::sqrt(ux * ux + uy * uy + uz * uz);
      ex = ux * inv, ey = uy * inv, ez = uz * inv;
      const double h = p.rod_half_length[r];
      const double mx = 0.5 * (xa + xb), my = 0.5 * (ya + yb), mz = 0.5 * (za + zb);
      xa = mx - h * ex, ya = my - h * ey, za = mz - h * ez;
      xb = mx + h * ex, yb = my + h * ey, zb = mz + h * ez;
      out.ex[r] = ex, out.ey[r] = ey, out.ez[r] = ez;
      const double half_axial = 0.5 * ((vbx - vax) * ex + (vby - vay) * ey + (vbz - vaz) * ez);
      vax += half_axial * ex, vay += half_axial * ey, vaz += half_axial * ez;
      vbx -= half_axial * ex, vby -= half_axial * ey, vbz -= half_axial * ez;
      const double qx = xb - xa, qy = yb - ya, qz = zb - za;
      KeepWorst(RelativeLengthError((qx * qx + qy * qy + qz * qz) * p.rod_inv_length[r] *
                                    p.rod_inv_length[r]),
                &worst);
      if constexpr (kTrace) {
        result.kinetic_energy_after +=
            vax * vax + vay * vay + vaz * vaz + vbx * vbx + vby * vby + vbz * vbz;
      }
    }
    out.x[a] = xa, out.y[a] = ya, out.z[a] = za, out.x[b] = xb, out.y[b] = yb, out.z[b] = zb;
    out.vx[a] = vax, out.vy[a] = vay, out.vz[a] = vaz;
    out.vx[b] = vbx, out.vy[b] = vby, out.vz[b] = vbz;
  }
  result.kinetic_energy *= half_mass;
  if constexpr (kPaper) {
    result.kinetic_energy_after = result.kinetic_energy;
  } else {
    result.kinetic_energy_after *= half_mass;
  }
  *rod_error = worst;
  return result;
}

// Projects the rods of `state` onto their lengths (positions only), stores their unit axes in
// `state`, and raises *rod_error to the worst relative rod-length error after the projection.
void ProjectRods(const Problem& p, const NodeState& state, double* rod_error) {
  for (std::size_t r = 0; r < p.rod_a.size(); ++r) {
    const int a = p.rod_a[r], b = p.rod_b[r];
    const double ux = state.x[b] - state.x[a], uy = state.y[b] - state.y[a],
                 uz = state.z[b] - state.z[a];
    const double inv = 1.0 / std::sqrt(ux * ux + uy * uy + uz * uz);
    const double ex = ux * inv, ey = uy * inv, ez = uz * inv;
    const double h = p.rod_half_length[r];
    const double mx = 0.5 * (state.x[a] + state.x[b]), my = 0.5 * (state.y[a] + state.y[b]),
                 mz = 0.5 * (state.z[a] + state.z[b]);
    state.x[a] = mx - h * ex, state.y[a] = my - h * ey, state.z[a] = mz - h * ez;
    state.x[b] = mx + h * ex, state.y[b] = my + h * ey, state.z[b] = mz + h * ez;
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
};

// The kinetic-damping loop (eqs. (3)-(6)) on two state buffers that alternate as the step's
// input and output. One iteration is one force evaluation and velocity update: either a
// leapfrog step or a detected kinetic-energy peak, after which every velocity is zeroed and the
// next iteration restarts with the half step of eq. (5) from the latest configuration (or, with
// back-step, from the configuration at the peak).
template <bool kPaper, bool kBackStep, bool kTrace>
Outcome Relax(const Problem& p, const DynamicRelaxationOptions& options, NodeState state[2],
              const Scratch& scratch, const SolveControl& control, EquilibriumTrace* trace) {
  const double dt = options.time_step;
  const double kick = dt / options.nodal_mass;  // Δt/m, eq. (3)
  const double half_mass = 0.5 * options.nodal_mass;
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
  for (int iteration = 0;; ++iteration) {
    NodeState& in = state[current];
    const StepOutcome step =
        Step<kPaper, kTrace>(p, in, state[1 - current], scratch, restart ? 0.5 * kick : kick, dt,
                             half_mass, &out.max_rod_error);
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
          ProjectRods(p, in, &out.max_rod_error);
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

template <bool kPaper, bool kBackStep>
Outcome RelaxWithTrace(const SolveControl& control, const Problem& p,
                       const DynamicRelaxationOptions& options, NodeState state[2],
                       const Scratch& scratch, EquilibriumTrace* trace) {
  return control.record_trace
             ? Relax<kPaper, kBackStep, true>(p, options, state, scratch, control, trace)
             : Relax<kPaper, kBackStep, false>(p, options, state, scratch, control, trace);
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
  // One allocation: two node states (6 arrays of #nodes and 3 of #rods each), cable forces.
  const int slots = 2 * num_cables + 1;
  std::vector<double> storage(2 * (6 * n + 3 * num_rods) + 3 * slots, 0.0);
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
    out =
        options_.back_step
            ? RelaxWithTrace<true, true>(control, problem, options_, state, scratch, &trace)
            : RelaxWithTrace<true, false>(control, problem, options_, state, scratch, &trace);
  } else {
    out =
        options_.back_step
            ? RelaxWithTrace<false, true>(control, problem, options_, state, scratch, &trace)
            : RelaxWithTrace<false, false>(control, problem, options_, state, scratch, &trace);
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
      os << "a non-finite force or velocity at iteration " << out.iterations << " (time_step "
         << options_.time_step << " s too large for nodal_mass " << options_.nodal_mass
         << " kg and the cable stiffness?); positions are the start";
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
     << (options_.back_step ? ", back-step" : "") << ")";
  result.message = os.str();
  return result;
}

}  // namespace tensegrity
