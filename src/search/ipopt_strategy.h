// Gradient-based force search with Ipopt (registry name "ipopt"): the score is the minimum of
// the signed edge distances d_fe(x*(F)) of the equilibrium x*(F), and minimising a minimum is
// minimising each (face, edge) distance and keeping the best (docs/architecture.md, "The score"), so every
// sub-problem is smooth:
//
//   minimise d_fe(x*(F))  over F in [f_min, f_max]^n
//   subject to  axis distance of every rod pair (a, b) >= r_a + r_b + min_rod_clearance + margin
//               (when the problem checks rod clearance), and optionally every actuated cable's
//               length within the actuator stroke.
//
// Formulations:
//  - nested: the variables are the forces only; every new F is one equilibrium solve with
//    problem.solver (EvaluateCandidate, counted against the budget and recorded), and the exact
//    gradients of d_fe and of the constraints come from the implicit function theorem
//    (optim/implicit_gradient.h, one factorisation per solve); Ipopt with an L-BFGS Hessian.
//  - simultaneous: the variables are the node positions, one multiplier per rod
//    (its compression) and the forces; the constraints are the force balance of every node
//    (sparse), the rod lengths, a gauge that fixes the six rigid motions, the rod gaps and
//    strokes as above, and stability with a margin (`min_stiffness`: without it the optimiser
//    walks to unstable equilibria, KKT points that no solver reaches); no equilibrium solve
//    inside the optimiser. Each start is initialised from one real solve, and the optimiser's
//    current forces (every `verify_every` iterations, and its final answer) are checked by a
//    real equilibrium solve from the structure's start + EvaluateCandidate: only such checked
//    candidates are recorded and count as results.
//
// This header does not need Ipopt: StrategyConfig holds IpoptStrategyOptions in every build.
// The strategy itself exists only in builds configured with -DTENSEGRITY_WITH_IPOPT=ON.
#pragma once

#include <stdexcept>
#include <string>

#include "search/strategy.h"

namespace tensegrity {

enum class IpoptFormulation {
  kNested,        // forces only; one equilibrium solve per new force vector
  kSimultaneous,  // positions, rod multipliers and forces; equilibrium as equality constraints
};

// "nested", "simultaneous".
inline const char* ToString(IpoptFormulation formulation) {
  switch (formulation) {
    case IpoptFormulation::kNested: return "nested";
    case IpoptFormulation::kSimultaneous: return "simultaneous";
  }
  return "unknown";
}

// Inverse of ToString; throws std::invalid_argument naming the valid values.
inline IpoptFormulation IpoptFormulationFromString(const std::string& name) {
  if (name == "nested") return IpoptFormulation::kNested;
  if (name == "simultaneous") return IpoptFormulation::kSimultaneous;
  throw std::invalid_argument("ipopt formulation '" + name +
                              "': unknown; must be nested or simultaneous");
}

struct IpoptStrategyOptions {
  // The formulation (see above). On the six-strut ball the simultaneous one reaches a better
  // score with far fewer equilibrium solves, at several times the CPU time per solve.
  IpoptFormulation formulation = IpoptFormulation::kNested;
  // Multi-start count, >= 1. Start points are drawn uniformly in [f_min, f_max]^n from
  // std::mt19937_64 seeded with RunOptions::seed, one after the other; the budget is shared out
  // evenly over the starts still to run (what a start leaves unused goes to the later ones).
  int starts = 4;
  // Whether further starts are drawn, each with all the budget left, once `starts` starts are
  // done and budget is left (sub-problems that converged early), so that the budget is spent.
  bool restart_until_budget = true;
  // (face, edge) sub-problems per start, >= 0: the pairs with the lowest distances at the start
  // point, in that order; 0 means every pair the objective considers (24 on the six-strut ball,
  // 3 with a support face, 1 with a target edge).
  int pairs_per_start = 1;
  // Ipopt iterations per sub-problem (max_iter), >= 1.
  int max_iterations = 1000;
  // Ipopt's convergence tolerance (tol) on the scaled NLP error, finite and > 0.
  double tolerance = 1e-7;
  // Budget in equilibrium solves when RunOptions::max_evaluations is 0, >= 1.
  int default_max_evaluations = 2000;
  // Safety margin added to every clearance constraint, m, finite and >= 0: Ipopt accepts
  // constraint violations up to its constr_viol_tol (set to a tenth of this when > 0), and
  // EvaluateCandidate accepts none.
  double constraint_margin = 1e-5;
  // Length the first quasi-Newton step should have, as a fraction of f_max − f_min, in (0, 1]:
  // the objective is scaled so that its gradient at the start point has this max-norm in
  // newtons (Ipopt's first L-BFGS matrix is the identity).
  double initial_step = 0.1;
  // L-BFGS memory (limited_memory_max_history), >= 1.
  int lbfgs_memory = 6;
  // Simultaneous only: verify the optimiser's current forces by a real equilibrium solve every
  // this many Ipopt iterations (and always at the end), >= 1.
  int verify_every = 5;
  // Simultaneous only: the equilibrium must be stable with this margin, N/m, finite and >= 0
  // (0: no stability constraint): a smooth soft minimum of the eigenvalues of the energy's
  // Hessian on the length-preserving, non-rigid motions must be at least this. Without it the
  // optimiser finds unstable equilibria, which no solver reaches from the structure's start.
  double min_stiffness = 1.0;
  // Largest residual nodal force (N) at which the implicit gradients are still taken, > 0
  // (SensitivityOptions::max_residual): a solver tolerance looser than this leaves the nested
  // formulation without gradients.
  double max_gradient_residual = 1e-3;

  // False with a message naming the field, value and rule. Defined in builds with Ipopt only
  // (ipopt_strategy.cc); without Ipopt the registry refuses "ipopt" before any options matter.
  bool IsValid(std::string* why) const;
};

#ifdef TENSEGRITY_WITH_IPOPT

// The Ipopt strategy. Deterministic: same seed → same result, whatever RunOptions::threads
// (Ipopt and every equilibrium solve run on the calling thread). The budget
// (RunOptions::max_evaluations, or default_max_evaluations) is never exceeded: an evaluation
// past it is refused and the sub-problem stopped from Ipopt's intermediate callback. Every
// equilibrium solve is recorded with RecordCandidate; one GenerationLog per sub-problem (its
// start point as `center`, every solve it made as a sample). Exceptions never cross Ipopt: one
// thrown by the equilibrium solver (or the progress callback) is caught in the callback, the
// sub-problem stopped, and rethrown after Ipopt has returned. RunOptions::progress is called
// after every Ipopt iteration (SearchProgress::generation counts them over all sub-problems),
// and SearchProblem::interrupt is checked there as well as before every solve.
class IpoptStrategy : public Strategy {
 public:
  // Throws std::invalid_argument for options that fail IsValid (naming the field).
  explicit IpoptStrategy(IpoptStrategyOptions options = {});

  std::string Name() const override { return "ipopt"; }
  bool IsValid(std::string* why) const override { return options_.IsValid(why); }
  const IpoptStrategyOptions& options() const { return options_; }

 protected:
  void DoRun(const SearchProblem& problem, const RunOptions& options,
             SearchResult* result) const override;

 private:
  IpoptStrategyOptions options_;
};

#endif  // TENSEGRITY_WITH_IPOPT

}  // namespace tensegrity
