// The baseline copy of the kernel (SSE2 on x86-64) and the choice between the copies.
#include "formfind/internal/dr_relax.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#include "formfind/internal/dr_kernel.h"
#include "formfind/internal/dr_kernel_entry.h"

namespace tensegrity::dr_internal {
namespace {

// The CPU's support, as the compiler's runtime library reads it (cpuid and, for the AVX
// register states, whether the operating system saves them: xgetbv).
bool CpuHas(KernelIsa isa) {
#if defined(TENSEGRITY_DR_X86_DISPATCH)
  switch (isa) {
    case KernelIsa::kBaseline:
      return true;
    case KernelIsa::kAvx2:
      return __builtin_cpu_supports("avx2");
    case KernelIsa::kAvx512:
      return __builtin_cpu_supports("avx512f");
  }
  return false;
#else
  return isa == KernelIsa::kBaseline;
#endif
}

KernelIsa ChooseKernelIsa() {
  KernelIsa cap = KernelIsa::kAvx512;
  if (const char* name = std::getenv("TENSEGRITY_DR_KERNEL")) {
    for (KernelIsa isa : {KernelIsa::kBaseline, KernelIsa::kAvx2, KernelIsa::kAvx512}) {
      if (std::strcmp(name, ToString(isa)) == 0) cap = isa;
    }
  }
  for (KernelIsa isa : {KernelIsa::kAvx512, KernelIsa::kAvx2}) {
    if (static_cast<int>(isa) <= static_cast<int>(cap) && KernelIsaAvailable(isa)) return isa;
  }
  return KernelIsa::kBaseline;
}

}  // namespace

const char* ToString(KernelIsa isa) {
  switch (isa) {
    case KernelIsa::kBaseline:
      return "baseline";
    case KernelIsa::kAvx2:
      return "avx2";
    case KernelIsa::kAvx512:
      return "avx512";
  }
  return "unknown";
}

bool KernelIsaAvailable(KernelIsa isa) { return CpuHas(isa); }

KernelIsa BestKernelIsa() {
  static const KernelIsa best = ChooseKernelIsa();
  return best;
}

Outcome RelaxBaseline(const Problem& p, const DynamicRelaxationOptions& options,
                      NodeState state[2], const Scratch& scratch, const Masses& masses,
                      const SolveControl& control, EquilibriumTrace* trace) {
  return RelaxWithOptions(p, options, state, scratch, masses, control, trace);
}

Outcome RelaxProblem(const Problem& problem, const DynamicRelaxationOptions& options,
                     const Positions& start, const SolveControl& control, EquilibriumTrace* trace,
                     Positions* positions) {
  return RelaxProblem(problem, options, start, control, trace, positions, BestKernelIsa());
}

Outcome RelaxProblem(const Problem& problem, const DynamicRelaxationOptions& options,
                     const Positions& start, const SolveControl& control, EquilibriumTrace* trace,
                     Positions* positions, KernelIsa isa) {
  const int n = problem.num_nodes;
  const int num_cables = problem.num_cables, num_rods = problem.num_rods;
  // One allocation: two node states (6 arrays of #nodes and 3 of #rods each), cable forces
  // (and stiffnesses and masses when the masses come from the stiffness).
  const int slots = 2 * num_cables + 1;
  const bool own_masses = options.mass_scheme != MassScheme::kUniform;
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

  Outcome out;
  switch (isa) {
#if defined(TENSEGRITY_DR_X86_DISPATCH)
    case KernelIsa::kAvx512:
      out = RelaxAvx512(problem, options, state, scratch, masses, control, trace);
      break;
    case KernelIsa::kAvx2:
      out = RelaxAvx2(problem, options, state, scratch, masses, control, trace);
      break;
#endif
    default:
      out = RelaxBaseline(problem, options, state, scratch, masses, control, trace);
      break;
  }

  if (out.termination == EquilibriumTermination::kDiverged) {
    *positions = start;  // the last state is meaningless; hand back the start
  } else {
    const NodeState& final_state = state[out.final_in_first ? 0 : 1];
    positions->resize(3, n);
    for (int i = 0; i < n; ++i) {
      positions->col(problem.node[i]) << final_state.x[i], final_state.y[i], final_state.z[i];
    }
  }
  return out;
}

bool BatchKernelHandles(const DynamicRelaxationOptions& options) {
  return options.rod_constraint == RodConstraint::kProjection &&
         options.mass_scheme == MassScheme::kUniform;
}

void RelaxBatchBaseline(const Problem& p, const DynamicRelaxationOptions& options,
                        const SolveControl& control, const BatchJob& job) {
  RelaxBatchWithOptions(p, options, control, job);
}

int BatchLanesBaseline() { return Wide::kLanes; }

int BatchLanes(KernelIsa isa) {
  switch (isa) {
#if defined(TENSEGRITY_DR_X86_DISPATCH)
    case KernelIsa::kAvx512:
      return BatchLanesAvx512();
    case KernelIsa::kAvx2:
      return BatchLanesAvx2();
#endif
    default:
      return BatchLanesBaseline();
  }
}

void RelaxBatch(const Problem& problem, const DynamicRelaxationOptions& options,
                const Positions& start, const std::vector<const double*>& actuations,
                const SolveControl& control, int threads, std::vector<Outcome>* outcomes,
                std::vector<Positions>* positions) {
  RelaxBatch(problem, options, start, actuations, control, threads, outcomes, positions,
             BestKernelIsa());
}

void RelaxBatch(const Problem& problem, const DynamicRelaxationOptions& options,
                const Positions& start, const std::vector<const double*>& actuations,
                const SolveControl& control, int threads, std::vector<Outcome>* outcomes,
                std::vector<Positions>* positions, KernelIsa isa) {
  const int count = static_cast<int>(actuations.size());
  const int n = problem.num_nodes;
  outcomes->assign(count, Outcome{});
  positions->assign(count, Positions());
  const int workers = std::max(1, std::min(threads, count));
  // Worker w relaxes the equilibria [count · w / workers, count · (w + 1) / workers).
  auto share = [&](int w) { return static_cast<int>(static_cast<long long>(count) * w / workers); };
  std::vector<std::thread> pool;
  const int lanes = BatchLanes(isa);
  // One at a time: options the batch kernel does not handle, or a share that would not fill
  // its lanes (each step costs the batch kernel about what it costs the single kernel times
  // the number of lanes, used or not).
  auto one_at_a_time = [&](int w) {
    Problem own = problem;
    for (int k = share(w); k < share(w + 1); ++k) {
      own.actuation.assign(actuations[k], actuations[k] + problem.num_cables);
      (*outcomes)[k] = RelaxProblem(own, options, start, control, nullptr, &(*positions)[k], isa);
    }
  };
  if (!BatchKernelHandles(options)) {
    for (int w = 1; w < workers; ++w) pool.emplace_back(one_at_a_time, w);
    one_at_a_time(0);
    for (std::thread& thread : pool) thread.join();
    return;
  }
  std::vector<double> start_kernel(3 * static_cast<std::size_t>(n));  // in the kernel's order
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) start_kernel[d * n + i] = start(d, problem.node[i]);
  }
  auto work = [&](int w) {
    const int first = share(w), size = share(w + 1) - first;
    if (size < lanes) {
      one_at_a_time(w);
      return;
    }
    std::vector<double> workspace(BatchWorkspaceSize(problem, lanes), 0.0);
    std::vector<double> final_positions(3 * static_cast<std::size_t>(n) * size);
    BatchJob job;
    job.count = size;
    job.actuations = actuations.data() + first;
    job.start = start_kernel.data();
    job.outcomes = outcomes->data() + first;
    job.positions = final_positions.data();
    job.workspace = workspace.data();
    switch (isa) {
#if defined(TENSEGRITY_DR_X86_DISPATCH)
      case KernelIsa::kAvx512:
        RelaxBatchAvx512(problem, options, control, job);
        break;
      case KernelIsa::kAvx2:
        RelaxBatchAvx2(problem, options, control, job);
        break;
#endif
      default:
        RelaxBatchBaseline(problem, options, control, job);
        break;
    }
    for (int k = 0; k < size; ++k) {  // as RelaxProblem hands them out
      Positions& x = (*positions)[first + k];
      if (job.outcomes[k].termination == EquilibriumTermination::kDiverged) {
        x = start;
        continue;
      }
      const double* final_state = final_positions.data() + 3 * static_cast<std::size_t>(n) * k;
      x.resize(3, n);
      for (int i = 0; i < n; ++i) {
        x.col(problem.node[i]) << final_state[i], final_state[n + i], final_state[2 * n + i];
      }
    }
  };
  for (int w = 1; w < workers; ++w) pool.emplace_back(work, w);
  work(0);
  for (std::thread& thread : pool) thread.join();
}

Eigen::VectorXd StiffnessMasses(const Problem& problem, const Positions& positions,
                                const DynamicRelaxationOptions& options) {
  const int n = problem.num_nodes;
  const int num_rods = problem.num_rods, slots = 2 * problem.num_cables + 1;
  std::vector<double> x(n), y(n), z(n), ex(num_rods), ey(num_rods), ez(num_rods);
  for (int i = 0; i < n; ++i) {  // in the kernel's node order
    const int node = problem.node[i];
    x[i] = positions(0, node), y[i] = positions(1, node), z[i] = positions(2, node);
  }
  for (int r = 0; r < num_rods; ++r) {
    const Eigen::Vector3d axis =
        (positions.col(problem.node[num_rods + r]) - positions.col(problem.node[r])).normalized();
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

}  // namespace tensegrity::dr_internal
