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
#include "search/ipopt_support.h"
#include "search/monte_carlo_evolution.h"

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

SearchContext::SearchContext(const SearchProblem& problem, const RunOptions& options,
                             SearchResult* result, int budget)
    : problem_(problem), options_(options), result_(result), budget_(budget),
      t0_(std::chrono::steady_clock::now()) {}

bool SearchContext::CanEvaluate() const {
  return !error_ && result_->evaluations < budget_;
}

std::optional<Sample> SearchContext::Evaluate(const Eigen::VectorXd& decision,
                                              GenerationLog* log) {
  if (!CanEvaluate()) return std::nullopt;
  try {
    CandidateEvaluation candidate = EvaluateCandidate(problem_, decision);
    Sample sample;
    sample.decision = decision;
    sample.converged = candidate.converged;
    sample.valid = candidate.valid;
    sample.score = candidate.converged ? candidate.evaluation.score
                                       : std::numeric_limits<double>::quiet_NaN();
    if (candidate.converged) {
      sample.positions = candidate.equilibrium.positions;
      sample.distances = candidate.evaluation.distances;
      sample.residual = candidate.equilibrium.residual;
    }
    if (log != nullptr) {
      log->scores.push_back(sample.score);
      log->valid.push_back(sample.valid);
      log->forces.push_back(decision);
      if (!candidate.converged) {
        ++log->failures;
      } else if (!candidate.valid) {
        ++log->invalid;
      } else if (log->best_sample < 0 || sample.score < log->min) {
        log->min = sample.score;
        log->best_sample = static_cast<int>(log->scores.size()) - 1;
      }
    }
    RecordCandidate(std::move(candidate), result_);
    return sample;
  } catch (...) {
    if (!error_) error_ = std::current_exception();
    return std::nullopt;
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
  if (problem_.interrupt != nullptr && problem_.interrupt->load(std::memory_order_relaxed)) {
    // Stop now, not at the next evaluation; Strategy::Run turns this into kInterrupted.
    Capture(std::make_exception_ptr(SearchInterrupted()));
    return false;
  }
  if (DeadlinePassed(problem_)) {
    Capture(std::make_exception_ptr(SearchTimeLimitReached()));
    return false;
  }
  ++iterations_;
  if (!options_.progress) return true;
  try {
    SearchProgress progress;
    progress.generation = iterations_;
    progress.total_generations = 0;
    progress.evaluations = result_->evaluations;
    progress.best_score = result_->found() ? result_->best.evaluation.score
                                           : std::numeric_limits<double>::quiet_NaN();
    progress.elapsed_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    options_.progress(progress);
    return true;
  } catch (...) {
    Capture(std::current_exception());
    return false;
  }
}

void SearchContext::RethrowIfFailed() const {
  if (error_) std::rethrow_exception(error_);
}

void FinishLog(GenerationLog* log) {
  double sum = 0.0;
  int count = 0;
  for (size_t s = 0; s < log->scores.size(); ++s) {
    if (log->valid[s]) {
      sum += log->scores[s];
      ++count;
    }
  }
  if (count > 0) log->mean = sum / count;
}

// ---- Problem pieces ------------------------------------------------------------------------

std::vector<EdgePair> ConsideredPairs(const Structure& structure,
                                      const EvaluationOptions& objective) {
  std::vector<EdgePair> pairs;
  const int faces = static_cast<int>(structure.closed_faces().size());
  for (int f = 0; f < faces; ++f) {
    if (objective.support_face && *objective.support_face != f) continue;
    for (int e = 0; e < 3; ++e) {
      if (objective.target_edge && *objective.target_edge != e) continue;
      pairs.push_back({f, e});
    }
  }
  return pairs;
}

ConstraintSet BuildConstraints(const SearchProblem& problem, double margin) {
  const Structure& structure = *problem.structure;
  ConstraintSet set;
  if (problem.validity.check_rod_clearance) {
    for (int a = 0; a < structure.num_rods(); ++a) {
      for (int b = a + 1; b < structure.num_rods(); ++b) {
        set.functions.push_back(std::make_unique<RodAxisDistanceFunction>(a, b));
        set.lower.push_back(structure.rod(a).radius + structure.rod(b).radius +
                            problem.validity.min_rod_clearance + margin);
        set.upper.push_back(kIpoptInfinity);
        set.nodes.push_back({structure.rod(a).node_a, structure.rod(a).node_b,
                             structure.rod(b).node_a, structure.rod(b).node_b});
      }
    }
  }
  const double lo = problem.validity.min_cable_length;
  const double hi = problem.validity.max_cable_length;
  if (!std::isnan(lo) || !std::isnan(hi)) {
    for (int i = 0; i < problem.dimension(); ++i) {
      const int c = problem.actuated_cables.empty() ? i : problem.actuated_cables[i];
      set.functions.push_back(std::make_unique<CableLengthFunction>(c));
      set.lower.push_back(std::isnan(lo) ? -kIpoptInfinity : lo + margin);
      set.upper.push_back(std::isnan(hi) ? kIpoptInfinity : hi - margin);
      set.nodes.push_back({structure.cable(c).node_a, structure.cable(c).node_b});
    }
  }
  return set;
}

Eigen::VectorXd ConstraintValues(const Structure& structure, const ConstraintSet& constraints,
                                 const Positions& positions) {
  Eigen::VectorXd values(constraints.size());
  for (int k = 0; k < constraints.size(); ++k) {
    values[k] = constraints.functions[k]->Evaluate(structure, positions, nullptr);
  }
  return values;
}

bool DecisionGradients(const SearchProblem& problem, const Sample& sample,
                       const std::vector<const PositionFunction*>& functions,
                       double max_residual, Eigen::MatrixXd* gradients, std::string* why) {
  const Structure& structure = *problem.structure;
  try {
    SensitivityOptions options;
    options.max_residual = max_residual;
    const EquilibriumSensitivity sensitivity(structure, problem.FullActuation(sample.decision),
                                             sample.positions, options);
    if (!sensitivity.nonsingular()) {
      *why = "the reduced Hessian is singular at the equilibrium: no gradient";
      return false;
    }
    const Eigen::MatrixXd all = sensitivity.Gradients(functions);  // #cables × #functions
    const int n = problem.dimension();
    gradients->resize(static_cast<Eigen::Index>(functions.size()), n);
    for (int i = 0; i < n; ++i) {
      const int c = problem.actuated_cables.empty() ? i : problem.actuated_cables[i];
      gradients->col(i) = all.row(c).transpose();
    }
    if (!gradients->allFinite()) {
      *why = "a gradient is not finite (rod axes touching or exactly parallel?)";
      return false;
    }
    return true;
  } catch (const std::invalid_argument& e) {
    *why = e.what();
    return false;
  }
}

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

namespace {

using Ipopt::Index;
using Ipopt::Number;

// ---- The nested formulation ----------------------------------------------------------------

// One smooth sub-problem: minimise d_fe(x*(F)) over the forces, the constraints in `constraints`.
// Every new force vector is one equilibrium solve through the SearchContext (recorded, counted);
// f, g, ∇f and the Jacobian at the same point share it, and the gradients (one factorisation)
// are computed the first time Ipopt asks for one.
class NestedNlp final : public Ipopt::TNLP {
 public:
  NestedNlp(SearchContext* context, const ConstraintSet* constraints, EdgePair pair,
            Sample start, int budget, double scaling, double max_residual, GenerationLog* log)
      : context_(context), problem_(context->problem()), constraints_(constraints),
        objective_(pair.face, pair.edge), pair_(pair), budget_(budget), scaling_(scaling),
        max_residual_(max_residual), log_(log) {
    start_ = start.decision;
    cache_.emplace_back(std::move(start));
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = problem_.dimension();
    m = constraints_->size();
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
      g_l[k] = constraints_->lower[k];
      g_u[k] = constraints_->upper[k];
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
    const Entry* entry = Lookup(n, x);
    if (entry == nullptr) return false;
    obj_value = entry->sample.distances[3 * pair_.face + pair_.edge];
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool /*new_x*/, Number* grad_f) override {
    Entry* entry = Lookup(n, x);
    if (entry == nullptr || !Gradients(entry)) return false;
    for (Index i = 0; i < n; ++i) grad_f[i] = entry->gradients(0, i);
    return true;
  }

  bool eval_g(Index n, const Number* x, bool /*new_x*/, Index m, Number* g) override {
    Entry* entry = Lookup(n, x);
    if (entry == nullptr) return false;
    if (entry->constraints.size() != m) {
      try {
        entry->constraints =
            ConstraintValues(*problem_.structure, *constraints_, entry->sample.positions);
      } catch (...) {
        context_->Capture(std::current_exception());
        return false;
      }
    }
    for (Index k = 0; k < m; ++k) g[k] = entry->constraints[k];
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
    Entry* entry = Lookup(n, x);
    if (entry == nullptr || !Gradients(entry)) return false;
    for (Index k = 0; k < m; ++k) {
      for (Index i = 0; i < n; ++i) values[k * n + i] = entry->gradients(1 + k, i);
    }
    return true;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode /*mode*/, Index /*iter*/, Number /*obj_value*/,
                             Number /*inf_pr*/, Number /*inf_du*/, Number /*mu*/,
                             Number /*d_norm*/, Number /*regularization_size*/,
                             Number /*alpha_du*/, Number /*alpha_pr*/, Index /*ls_trials*/,
                             const Ipopt::IpoptData* /*ip_data*/,
                             Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    ++iterations_;
    if (!context_->ReportIteration()) return false;
    if (context_->failed()) return false;
    if (refused_ || evaluations_ >= budget_ || !context_->CanEvaluate()) {
      budget_stop_ = true;
      return false;
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn /*status*/, Index /*n*/, const Number* /*x*/,
                         const Number* /*z_L*/, const Number* /*z_U*/, Index /*m*/,
                         const Number* /*g*/, const Number* /*lambda*/, Number /*obj_value*/,
                         const Ipopt::IpoptData* /*ip_data*/,
                         Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    // Nothing to do: every point Ipopt evaluated was solved and recorded already, the final one
    // included, and only those recorded candidates count as results.
  }

  int iterations() const { return iterations_; }
  int evaluations() const { return evaluations_; }
  bool budget_stop() const { return budget_stop_ || refused_; }

 private:
  struct Entry {
    explicit Entry(Sample s) : sample(std::move(s)) {}
    Sample sample;
    Eigen::VectorXd constraints;  // empty until asked for
    int gradient_state = 0;       // 0: not computed, 1: ok, −1: failed
    Eigen::MatrixXd gradients;    // (1 + m) × n: ∇f then the constraint Jacobian
  };

  // The entry of force vector x, solving it when new; nullptr when it cannot be evaluated (the
  // budget is spent, an exception was caught) or did not converge.
  Entry* Lookup(Index n, const Number* x) {
    const Eigen::Map<const Eigen::VectorXd> point(x, n);
    for (Entry& entry : cache_) {
      if (entry.sample.decision == point) return entry.sample.converged ? &entry : nullptr;
    }
    if (context_->failed()) return nullptr;
    if (evaluations_ >= budget_ || !context_->CanEvaluate()) {
      refused_ = true;
      return nullptr;
    }
    // Ipopt keeps its iterates in the bounds (bound_relax_factor 0); clamp against rounding.
    Eigen::VectorXd decision = point;
    for (Index i = 0; i < n; ++i) {
      decision[i] = std::clamp(decision[i], problem_.force_min, problem_.force_max);
    }
    std::optional<Sample> sample = context_->Evaluate(decision, log_);
    if (!sample) return nullptr;  // an exception was captured
    ++evaluations_;
    sample->decision = point;  // the cache key is what Ipopt passed
    // The most recent points are the ones Ipopt comes back to; keep a short history.
    if (cache_.size() >= kCacheSize) cache_.erase(cache_.begin());
    cache_.emplace_back(std::move(*sample));
    Entry& entry = cache_.back();
    return entry.sample.converged ? &entry : nullptr;
  }

  bool Gradients(Entry* entry) {
    if (entry->gradient_state == 0) {
      std::vector<const PositionFunction*> functions{&objective_};
      for (const auto& f : constraints_->functions) functions.push_back(f.get());
      std::string why;
      try {
        const bool ok = DecisionGradients(problem_, entry->sample, functions, max_residual_,
                                          &entry->gradients, &why);
        entry->gradient_state = ok ? 1 : -1;
        if (!ok) context_->NoteGradientFailure(why);
      } catch (...) {
        context_->Capture(std::current_exception());
        return false;
      }
    }
    return entry->gradient_state == 1;
  }

  static constexpr size_t kCacheSize = 8;

  SearchContext* context_;
  const SearchProblem& problem_;
  const ConstraintSet* constraints_;
  EdgeDistanceFunction objective_;
  EdgePair pair_;
  int budget_;
  double scaling_;
  double max_residual_;
  GenerationLog* log_;
  Eigen::VectorXd start_;
  std::vector<Entry> cache_;
  int evaluations_ = 0;
  int iterations_ = 0;
  bool refused_ = false;
  bool budget_stop_ = false;
};

}  // namespace

// Runs the nested formulation's sub-problems from one start. See ipopt_support.h.
void RunNestedStart(SearchContext* context, Ipopt::IpoptApplication* app,
                    const IpoptStrategyOptions& options, const ConstraintSet& constraints,
                    const std::vector<EdgePair>& pairs, const Eigen::VectorXd& start,
                    int start_budget, StartSummary* summary) {
  const SearchProblem& problem = context->problem();
  GenerationLog first_log;
  first_log.center = start;
  std::optional<Sample> probe = context->Evaluate(start, &first_log);
  if (!probe) {
    FinishLog(&first_log);
    context->result()->generations.push_back(std::move(first_log));
    return;
  }
  int used = 1;
  if (!probe->converged) {
    ++summary->failed_starts;
    FinishLog(&first_log);
    context->result()->generations.push_back(std::move(first_log));
    return;
  }
  // The pairs to optimise: the lowest distances at the start first (ties: lower index).
  std::vector<EdgePair> order = pairs;
  std::stable_sort(order.begin(), order.end(), [&](const EdgePair& a, const EdgePair& b) {
    return probe->distances[3 * a.face + a.edge] < probe->distances[3 * b.face + b.edge];
  });
  const int count = options.pairs_per_start == 0
                        ? static_cast<int>(order.size())
                        : std::min<int>(options.pairs_per_start, static_cast<int>(order.size()));
  // The objective's scale from its gradient at the start (see get_scaling_parameters).
  const double step = options.initial_step * (problem.force_max - problem.force_min);

  for (int p = 0; p < count; ++p) {
    if (!context->CanEvaluate()) break;
    const EdgePair pair = order[p];
    GenerationLog log;
    GenerationLog* target = p == 0 ? &first_log : &log;
    if (p > 0) log.center = start;
    const EdgeDistanceFunction objective(pair.face, pair.edge);
    Eigen::MatrixXd gradient;
    std::string why;
    double scaling = 1.0;
    if (DecisionGradients(problem, *probe, {&objective}, options.max_gradient_residual, &gradient,
                          &why) &&
        gradient.cwiseAbs().maxCoeff() > 0 && step > 0) {
      scaling = step / gradient.cwiseAbs().maxCoeff();
    } else {
      context->NoteGradientFailure(why.empty() ? "zero gradient at the start" : why);
      ++summary->failed_starts;
      if (p == 0) {
        FinishLog(&first_log);
        context->result()->generations.push_back(std::move(first_log));
      }
      return;
    }
    const int pairs_left = count - p;
    const int budget = std::max(1, (start_budget - used) / pairs_left);
    Ipopt::SmartPtr<NestedNlp> nlp =
        new NestedNlp(context, &constraints, pair, *probe, budget, scaling,
                      options.max_gradient_residual, target);
    const Ipopt::ApplicationReturnStatus status = app->OptimizeTNLP(nlp);
    used += nlp->evaluations();
    summary->Add(static_cast<int>(status), nlp->iterations(), nlp->budget_stop());
    FinishLog(target);
    context->result()->generations.push_back(std::move(*target));
    if (context->failed()) return;
  }
}

}  // namespace ipopt_internal

IpoptStrategy::IpoptStrategy(IpoptStrategyOptions options) : options_(std::move(options)) {}

void IpoptStrategy::DoRun(const SearchProblem& problem, const RunOptions& options,
                          SearchResult* result) const {
  using namespace ipopt_internal;
  const int budget =
      options.max_evaluations > 0 ? options.max_evaluations : options_.default_max_evaluations;
  SearchContext context(problem, options, result, budget);
  const std::vector<EdgePair> pairs = ConsideredPairs(*problem.structure, problem.objective);
  const ConstraintSet constraints = BuildConstraints(problem, options_.constraint_margin);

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
  const int n = problem.dimension();
  StartSummary summary;
  int started = 0;
  while (context.CanEvaluate() &&
         (started < options_.starts || options_.restart_until_budget)) {
    Eigen::VectorXd start(n);
    for (int i = 0; i < n; ++i) {
      start[i] = problem.force_min + (problem.force_max - problem.force_min) * UnitUniform(rng());
    }
    const int starts_left = std::max(1, options_.starts - started);
    const int start_budget = std::max(1, (budget - result->evaluations) / starts_left);
    ++started;
    if (options_.formulation == IpoptFormulation::kNested) {
      RunNestedStart(&context, GetRawPtr(app), options_, constraints, pairs, start, start_budget,
                     &summary);
    } else {
      RunSimultaneousStart(&context, GetRawPtr(app), options_, constraints, pairs, start,
                           start_budget, &summary);
    }
    context.RethrowIfFailed();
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
  if (budget_spent) os << ", budget of " << budget << " solves spent";
  if (result->found()) os << "; best score " << result->best.evaluation.score << " m";
  result->message = os.str();
}

}  // namespace tensegrity
