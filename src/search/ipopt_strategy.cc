#include "search/ipopt_strategy.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>

#include "optim/implicit_gradient.h"
#include "search/candidate_evaluator.h"
#include "search/internal/ipopt_support.h"

namespace tensegrity {

bool IpoptStrategyOptions::IsValid(std::string* why) const {
  auto fail = [why](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  auto num = [](double value) {
    std::ostringstream os;
    os.precision(6);
    os << value;
    return os.str();
  };
  if (formulation != IpoptFormulation::kNested &&
      formulation != IpoptFormulation::kSimultaneous) {
    return fail("formulation = " + std::to_string(static_cast<int>(formulation)) +
                "; must be nested or simultaneous");
  }
  if (starts < 1) return fail("starts = " + std::to_string(starts) + "; must be >= 1");
  if (pairs_per_start < 0) {
    return fail("pairs_per_start = " + std::to_string(pairs_per_start) +
                "; must be >= 0 (0 = every pair the objective considers)");
  }
  if (max_iterations < 1) {
    return fail("max_iterations = " + std::to_string(max_iterations) + "; must be >= 1");
  }
  if (!std::isfinite(tolerance) || tolerance <= 0) {
    return fail("tolerance = " + num(tolerance) + "; must be finite and > 0");
  }
  if (default_max_evaluations < 1) {
    return fail("default_max_evaluations = " + std::to_string(default_max_evaluations) +
                "; must be >= 1");
  }
  if (!std::isfinite(constraint_margin) || constraint_margin < 0) {
    return fail("constraint_margin = " + num(constraint_margin) + " m; must be finite and >= 0");
  }
  if (!(initial_step > 0 && initial_step <= 1)) {
    return fail("initial_step = " + num(initial_step) + "; must be in (0, 1]");
  }
  if (lbfgs_memory < 1) {
    return fail("lbfgs_memory = " + std::to_string(lbfgs_memory) + "; must be >= 1");
  }
  if (verify_every < 1) {
    return fail("verify_every = " + std::to_string(verify_every) + "; must be >= 1");
  }
  if (!std::isfinite(min_stiffness) || min_stiffness < 0) {
    return fail("min_stiffness = " + num(min_stiffness) + " N/m; must be finite and >= 0");
  }
  if (!std::isfinite(max_gradient_residual) || max_gradient_residual <= 0) {
    return fail("max_gradient_residual = " + num(max_gradient_residual) +
                " N; must be finite and > 0");
  }
  return true;
}

namespace ipopt_internal {

// ---- SearchContext -------------------------------------------------------------------------

SearchContext::SearchContext(CandidateEvaluator* evaluator, std::function<void(int)> report)
    : evaluator_(evaluator), report_(std::move(report)) {}

bool SearchContext::CanEvaluate() const { return !error_ && evaluator_->remaining() > 0; }

const EvaluatedPoint* SearchContext::Evaluate(const Eigen::VectorXd& decision) {
  if (error_) return nullptr;
  try {
    return evaluator_->Evaluate(decision);
  } catch (...) {
    error_ = std::current_exception();
    return nullptr;
  }
}

void SearchContext::Capture(std::exception_ptr error) {
  if (!error_) error_ = std::move(error);
}

void SearchContext::NoteGradientFailure(const std::string& why) {
  ++gradient_failures_;
  if (first_gradient_failure_.empty()) first_gradient_failure_ = why;
}

bool SearchContext::ReportIteration() {
  if (error_) return false;
  const SearchProblem& problem = evaluator_->problem();
  if (problem.interrupt != nullptr && problem.interrupt->load(std::memory_order_relaxed)) {
    // Stop now, not at the next evaluation; Strategy::Run turns this into kInterrupted.
    Capture(std::make_exception_ptr(SearchInterrupted()));
    return false;
  }
  if (DeadlinePassed(problem)) {
    Capture(std::make_exception_ptr(SearchTimeLimitReached()));
    return false;
  }
  ++iterations_;
  try {
    report_(iterations_);
    return true;
  } catch (...) {
    Capture(std::current_exception());
    return false;
  }
}

void SearchContext::RethrowIfFailed() const {
  if (error_) std::rethrow_exception(error_);
}

// ---- Ipopt settings and outcomes -----------------------------------------------------------

void SetCommonIpoptOptions(Ipopt::IpoptApplication* app, const IpoptStrategyOptions& options) {
  Ipopt::SmartPtr<Ipopt::OptionsList> list = app->Options();
  list->SetIntegerValue("print_level", 0);
  list->SetStringValue("sb", "yes");
  list->SetStringValue("hessian_approximation", "limited-memory");
  list->SetIntegerValue("limited_memory_max_history", options.lbfgs_memory);
  list->SetIntegerValue("max_iter", options.max_iterations);
  list->SetNumericValue("tol", options.tolerance);
  list->SetNumericValue("constr_viol_tol",
                        options.constraint_margin > 0 ? options.constraint_margin / 10 : 1e-8);
  list->SetStringValue("nlp_scaling_method", "user-scaling");
  // Every evaluated force vector must lie in [f_min, f_max] (EvaluateCandidate refuses others).
  list->SetNumericValue("bound_relax_factor", 0.0);
  list->SetStringValue("honor_original_bounds", "yes");
  list->SetStringValue("mu_strategy", "adaptive");
}

std::string StatusName(int status) {
  switch (static_cast<Ipopt::ApplicationReturnStatus>(status)) {
    case Ipopt::Solve_Succeeded: return "converged";
    case Ipopt::Solved_To_Acceptable_Level: return "acceptable";
    case Ipopt::Infeasible_Problem_Detected: return "infeasible";
    case Ipopt::Search_Direction_Becomes_Too_Small: return "step too small";
    case Ipopt::Diverging_Iterates: return "diverging";
    case Ipopt::User_Requested_Stop: return "stopped";
    case Ipopt::Feasible_Point_Found: return "feasible point";
    case Ipopt::Maximum_Iterations_Exceeded: return "max iterations";
    case Ipopt::Restoration_Failed: return "restoration failed";
    case Ipopt::Error_In_Step_Computation: return "step computation error";
    case Ipopt::Maximum_CpuTime_Exceeded: return "max cpu time";
    case Ipopt::Not_Enough_Degrees_Of_Freedom: return "not enough degrees of freedom";
    case Ipopt::Invalid_Problem_Definition: return "invalid problem";
    case Ipopt::Invalid_Option: return "invalid option";
    case Ipopt::Invalid_Number_Detected: return "invalid number";
    case Ipopt::Unrecoverable_Exception: return "unrecoverable exception";
    case Ipopt::NonIpopt_Exception_Thrown: return "non-Ipopt exception";
    case Ipopt::Insufficient_Memory: return "insufficient memory";
    case Ipopt::Internal_Error: return "internal error";
  }
  return "status " + std::to_string(status);
}

bool IsConvergedStatus(int status) {
  return status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level;
}

void StartSummary::Add(int status, int iterations, bool budget_stop) {
  ++subproblems;
  total_iterations += iterations;
  if (budget_stop) {
    ++budget_stops;
    ++statuses["stopped by the budget"];
    return;
  }
  if (IsConvergedStatus(status)) ++converged;
  ++statuses[StatusName(status)];
}

std::string StartSummary::Statuses() const {
  std::string out;
  for (const auto& [name, count] : statuses) {
    if (!out.empty()) out += ", ";
    out += std::to_string(count) + " " + name;
  }
  return out.empty() ? "none run" : out;
}

// ---- One start, either formulation --------------------------------------------------------

void RunStart(SearchContext* context, Ipopt::IpoptApplication* app,
              const IpoptStrategyOptions& options, const Eigen::VectorXd& start, int start_budget,
              const SubproblemFactory& make, StartSummary* summary) {
  CandidateEvaluator& evaluator = context->evaluator();
  SearchResult* result = context->result();
  auto push_log = [&]() {
    GenerationLog log = evaluator.TakeLog();
    log.center = start;
    result->generations.push_back(std::move(log));
  };
  const EvaluatedPoint* probe = context->Evaluate(start);
  if (probe == nullptr || !probe->converged) {
    if (probe != nullptr) ++summary->failed_starts;
    push_log();
    return;
  }
  // The pairs to optimise: the lowest distances at the start first (ties: lower index).
  const int num_pairs = static_cast<int>(evaluator.pairs().size());
  std::vector<int> order(num_pairs);
  for (int p = 0; p < num_pairs; ++p) order[p] = p;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return evaluator.Objective(*probe, a) < evaluator.Objective(*probe, b);
  });
  const int count = options.pairs_per_start == 0 ? num_pairs
                                                 : std::min(options.pairs_per_start, num_pairs);
  // The start stays cached (with its gradients) while its sub-problems run.
  evaluator.SetPinned(*probe, true);
  struct Unpin {
    CandidateEvaluator& evaluator;
    const EvaluatedPoint& point;
    ~Unpin() { evaluator.SetPinned(point, false); }
  } unpin{evaluator, *probe};
  int used = 1;
  for (int p = 0; p < count; ++p) {
    if (!context->CanEvaluate()) break;
    Ipopt::SmartPtr<SubproblemNlp> nlp = make(order[p], *probe);
    if (!Ipopt::IsValid(nlp)) {
      ++summary->failed_starts;
      if (p == 0) push_log();
      return;
    }
    const int budget = std::max(1, (start_budget - used) / (count - p));
    const int before = result->evaluations;
    evaluator.SetRunLimit(budget);
    const Ipopt::ApplicationReturnStatus status = app->OptimizeTNLP(nlp);
    evaluator.SetRunLimit(-1);
    used += result->evaluations - before;
    summary->Add(static_cast<int>(status), nlp->iterations(), nlp->budget_stop());
    push_log();
    if (context->failed()) return;
  }
}

namespace {

using Ipopt::Index;
using Ipopt::Number;

// ---- The nested formulation ----------------------------------------------------------------

// One smooth sub-problem: minimise the evaluator's objective of `pair` over the forces, subject
// to its ValidityConstraints. Every new force vector is one equilibrium solve through the
// evaluator (recorded, counted, cached); f, g, ∇f and the Jacobian at the same point share it,
// and the gradients (one factorisation, one solve for the objective and every constraint) are
// computed the first time Ipopt asks for one.
class NestedNlp final : public SubproblemNlp {
 public:
  NestedNlp(SearchContext* context, int pair, const EvaluatedPoint& start, double scaling)
      : SubproblemNlp(context, pair), evaluator_(context->evaluator()),
        problem_(context->problem()), constraints_(evaluator_.validity_constraints()),
        start_(start.decision), scaling_(scaling) {}

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = problem_.dimension();
    m = constraints_.size();
    nnz_jac_g = n * m;
    nnz_h_lag = 0;
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    for (Index i = 0; i < n; ++i) {
      x_l[i] = problem_.force_min;
      x_u[i] = problem_.force_max;
    }
    for (Index k = 0; k < m; ++k) {
      g_l[k] = IpoptBound(constraints_.constraints()[k].lower);
      g_u[k] = IpoptBound(constraints_.constraints()[k].upper);
    }
    return true;
  }

  bool get_scaling_parameters(Number& obj_scaling, bool& use_x_scaling, Index /*n*/,
                              Number* /*x_scaling*/, bool& use_g_scaling, Index m,
                              Number* g_scaling) override {
    // Distances in metres with gradients of ~1e-3 m/N: one common factor for the objective and
    // every constraint (all distances or lengths) makes the first L-BFGS step `initial_step`.
    obj_scaling = scaling_;
    use_x_scaling = false;
    use_g_scaling = true;
    for (Index k = 0; k < m; ++k) g_scaling[k] = scaling_;
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* /*z_L*/,
                          Number* /*z_U*/, Index /*m*/, bool init_lambda,
                          Number* /*lambda*/) override {
    if (!init_x || init_z || init_lambda) return false;
    for (Index i = 0; i < n; ++i) x[i] = start_[i];
    return true;
  }

  bool eval_f(Index n, const Number* x, bool /*new_x*/, Number& obj_value) override {
    const EvaluatedPoint* point = Lookup(n, x);
    if (point == nullptr) return false;
    obj_value = evaluator_.Objective(*point, pair_);
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool /*new_x*/, Number* grad_f) override {
    const Gradient* gradient = Gradients(n, x);
    if (gradient == nullptr) return false;
    for (Index i = 0; i < n; ++i) grad_f[i] = gradient->objective[i];
    return true;
  }

  bool eval_g(Index n, const Number* x, bool /*new_x*/, Index m, Number* g) override {
    const EvaluatedPoint* point = Lookup(n, x);
    if (point == nullptr) return false;
    for (Index k = 0; k < m; ++k) g[k] = point->constraint_values[k];
    return true;
  }

  bool eval_jac_g(Index n, const Number* x, bool /*new_x*/, Index m, Index nele_jac, Index* iRow,
                  Index* jCol, Number* values) override {
    if (values == nullptr) {
      for (Index k = 0; k < nele_jac; ++k) {
        iRow[k] = k / n;
        jCol[k] = k % n;
      }
      return true;
    }
    const Gradient* gradient = Gradients(n, x);
    if (gradient == nullptr) return false;
    for (Index k = 0; k < m; ++k) {
      for (Index i = 0; i < n; ++i) values[k * n + i] = gradient->jacobian(k, i);
    }
    return true;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode /*mode*/, Index /*iter*/, Number /*obj_value*/,
                             Number /*inf_pr*/, Number /*inf_du*/, Number /*mu*/,
                             Number /*d_norm*/, Number /*regularization_size*/,
                             Number /*alpha_du*/, Number /*alpha_pr*/, Index /*ls_trials*/,
                             const Ipopt::IpoptData* /*ip_data*/,
                             Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    return CountIteration() && BudgetLeft();
  }

  void finalize_solution(Ipopt::SolverReturn /*status*/, Index /*n*/, const Number* /*x*/,
                         const Number* /*z_L*/, const Number* /*z_U*/, Index /*m*/,
                         const Number* /*g*/, const Number* /*lambda*/, Number /*obj_value*/,
                         const Ipopt::IpoptData* /*ip_data*/,
                         Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    // Nothing to do: every point Ipopt evaluated was solved and recorded already, the final one
    // included, and only those recorded candidates count as results.
  }

 private:
  struct Gradient {
    Eigen::VectorXd decision;
    bool ok = false;
    Eigen::VectorXd objective;  // ∇f, n
    Eigen::MatrixXd jacobian;   // m × n
  };

  // The converged point of force vector x (clamped into the bounds against rounding: Ipopt keeps
  // its iterates there, bound_relax_factor 0), solving it when new; nullptr when it cannot be
  // evaluated (the budget or run limit is spent, an exception was caught) or did not converge.
  const EvaluatedPoint* Lookup(Index n, const Number* x) {
    Eigen::VectorXd decision = Eigen::Map<const Eigen::VectorXd>(x, n);
    for (Index i = 0; i < n; ++i) {
      decision[i] = std::clamp(decision[i], problem_.force_min, problem_.force_max);
    }
    const EvaluatedPoint* point = context_->Evaluate(decision);
    if (point == nullptr) {
      if (!context_->failed()) budget_stop_ = true;  // refused by the budget
      return nullptr;
    }
    return point->converged ? point : nullptr;
  }

  // ∇f and the constraint Jacobian at x, once per point.
  const Gradient* Gradients(Index n, const Number* x) {
    const EvaluatedPoint* point = Lookup(n, x);
    if (point == nullptr) return nullptr;
    for (const Gradient& g : gradients_) {
      if (g.decision.size() == point->decision.size() && g.decision == point->decision) {
        return g.ok ? &g : nullptr;
      }
    }
    Gradient g;
    g.decision = point->decision;
    const bool ok = Guard([&] {
      g.ok = evaluator_.ObjectiveAndFunctionGradients(*point, pair_, &g.objective, &g.jacobian);
      if (!g.ok) context_->NoteGradientFailure(point->message);
      return true;
    });
    if (!ok) return nullptr;
    if (gradients_.size() >= kGradientCacheSize) gradients_.erase(gradients_.begin());
    gradients_.push_back(std::move(g));
    return gradients_.back().ok ? &gradients_.back() : nullptr;
  }

  static constexpr size_t kGradientCacheSize = 8;

  CandidateEvaluator& evaluator_;
  const SearchProblem& problem_;
  const ValidityConstraints& constraints_;
  Eigen::VectorXd start_;
  double scaling_;
  std::vector<Gradient> gradients_;
};

}  // namespace

SubproblemFactory NestedFactory(SearchContext* context, const IpoptStrategyOptions& options) {
  return [context, &options](int pair, const EvaluatedPoint& start) {
    const SearchProblem& problem = context->problem();
    // The objective's scale from its gradient at the start (see get_scaling_parameters).
    const double step = options.initial_step * (problem.force_max - problem.force_min);
    Eigen::VectorXd gradient;
    const EvaluatedPoint* point = &start;  // pinned in the evaluator's cache by RunStart
    Ipopt::SmartPtr<SubproblemNlp> nlp;
    if (context->evaluator().ObjectiveGradient(*point, pair, &gradient) &&
        gradient.cwiseAbs().maxCoeff() > 0 && step > 0) {
      nlp = new NestedNlp(context, pair, start, step / gradient.cwiseAbs().maxCoeff());
    } else {
      context->NoteGradientFailure(point->message.empty() ? "zero gradient at the start"
                                                          : point->message);
    }
    return nlp;
  };
}

}  // namespace ipopt_internal

IpoptStrategy::IpoptStrategy(IpoptStrategyOptions options) : options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("strategy 'ipopt' options: " + why);
}

void IpoptStrategy::DoRun(const SearchProblem& problem, const RunOptions& options,
                          SearchResult* result) const {
  using namespace ipopt_internal;
  RequireGradientObjective(problem, Name());
  if (options_.formulation == IpoptFormulation::kSimultaneous &&
      problem.objective_kind != ObjectiveKind::kNominal) {
    throw std::invalid_argument(
        "strategy " + Name() + ": objective " + ToString(problem.objective_kind) +
        " needs the nested formulation (the simultaneous one optimises the nominal distance of "
        "the positions it carries)");
  }
  const auto t0 = std::chrono::steady_clock::now();
  const int budget =
      options.max_evaluations > 0 ? options.max_evaluations : options_.default_max_evaluations;
  CandidateEvaluator evaluator(
      problem,
      {.constraint_margin = options_.constraint_margin,
       .sensitivity_max_residual = options_.max_gradient_residual,
       .polish_for_gradients = false,
       .cache_size = 8},
      result, budget);
  SearchContext context(&evaluator, [&](int iterations) {
    ReportProgress(options, *result, t0, iterations, 0);
  });
  const SubproblemFactory make = options_.formulation == IpoptFormulation::kNested
                                     ? NestedFactory(&context, options_)
                                     : SimultaneousFactory(&context, options_);

  // Quiet: no console journal at all, no options file read.
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = new Ipopt::IpoptApplication(false);
  SetCommonIpoptOptions(GetRawPtr(app), options_);
  const Ipopt::ApplicationReturnStatus init = app->Initialize("");
  if (init != Ipopt::Solve_Succeeded) {
    result->termination = SearchTermination::kFailed;
    result->message = "Ipopt failed to initialise (" + StatusName(static_cast<int>(init)) + ")";
    return;
  }

  // Start points are drawn one after the other from one generator, so that the k-th start is the
  // same whatever happened before it.
  std::mt19937_64 rng(options.seed);
  StartSummary summary;
  int started = 0;
  bool repeated_start = false;
  while (context.CanEvaluate() &&
         (started < options_.starts || options_.restart_until_budget)) {
    const Eigen::VectorXd start = DrawStarts(problem, 1, &rng)[0];
    const int starts_left = std::max(1, options_.starts - started);
    const int start_budget = std::max(1, (budget - result->evaluations) / starts_left);
    ++started;
    const int before = result->evaluations;
    RunStart(&context, GetRawPtr(app), options_, start, start_budget, make, &summary);
    context.RethrowIfFailed();
    // A start that solved nothing new (a zero-width force box draws the same start again, whose
    // points the evaluator has cached) cannot add anything: stop instead of repeating it.
    if (result->evaluations == before) {
      repeated_start = true;
      break;
    }
  }

  const bool budget_spent = result->evaluations >= budget;
  if (budget_spent && (started < options_.starts || summary.budget_stops > 0)) {
    result->termination = SearchTermination::kBudgetExhausted;
  } else if (summary.subproblems > 0 && summary.converged == summary.subproblems) {
    result->termination = SearchTermination::kConverged;
  } else {
    result->termination = SearchTermination::kCompleted;
  }
  std::ostringstream os;
  os.precision(6);
  os << ToString(options_.formulation) << " formulation, " << started << " starts ("
     << options_.starts << " planned), " << summary.subproblems << " sub-problems ("
     << summary.Statuses() << "), " << context.iterations() << " Ipopt iterations";
  if (summary.failed_starts > 0) {
    os << ", " << summary.failed_starts << " starts without a usable equilibrium or gradient";
  }
  if (context.gradient_failures() > 0) {
    os << ", " << context.gradient_failures()
       << " points without gradients (first: " << context.first_gradient_failure() << ")";
  }
  if (repeated_start) os << ", stopped at a start that solved nothing new";
  if (budget_spent) os << ", budget of " << budget << " solves spent";
  if (result->found()) os << "; best score " << result->best.evaluation.score << " m";
  result->message = os.str();
}

}  // namespace tensegrity
