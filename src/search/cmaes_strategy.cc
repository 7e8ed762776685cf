#include "search/cmaes_strategy.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>

#include "formfind/internal/format.h"
#include "search/monte_carlo_evolution.h"
#include "search/candidate_evaluator.h"

namespace tensegrity {
namespace {

using internal::Fail;
// Option values in messages: 6 significant digits.
std::string Num(double value) { return internal::FormatNumber(value, 6); }

// Standard normal numbers by the Box–Muller transform from one std::mt19937_64 stream (identical
// with every standard library, unlike std::normal_distribution).
class NormalSource {
 public:
  explicit NormalSource(std::mt19937_64* rng) : rng_(rng) {}
  double operator()() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = UnitUniform((*rng_)()), u2 = UnitUniform((*rng_)());
    const double radius = std::sqrt(-2.0 * std::log(1.0 - u1));  // 1 − u1 in (0, 1]
    const double angle = 2.0 * 3.14159265358979323846 * u2;
    spare_ = radius * std::sin(angle);
    has_spare_ = true;
    return radius * std::cos(angle);
  }

 private:
  std::mt19937_64* rng_;
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace

bool CmaesStrategyOptions::IsValid(std::string* why) const {
  if (population != 0 && population < 2) {
    return Fail(why, "population = " + std::to_string(population) +
                         "; must be 0 (the default 4 + 3 ln n) or >= 2");
  }
  if (!(sigma0 > 0 && sigma0 <= 1)) {
    return Fail(why, "sigma0 = " + Num(sigma0) + "; must be in (0, 1] (a fraction of the force range)");
  }
  if (max_generations < 0) {
    return Fail(why, "max_generations = " + std::to_string(max_generations) +
                         "; must be >= 0 (0 = until the budget is spent)");
  }
  if (default_max_evaluations < 1) {
    return Fail(why, "default_max_evaluations = " + std::to_string(default_max_evaluations) +
                         "; must be >= 1");
  }
  if (!(penalty_weight > 0 && std::isfinite(penalty_weight))) {
    return Fail(why, "penalty_weight = " + Num(penalty_weight) + "; must be finite and > 0");
  }
  if (!(bounds_penalty >= 0 && std::isfinite(bounds_penalty))) {
    return Fail(why, "bounds_penalty = " + Num(bounds_penalty) + " m; must be finite and >= 0");
  }
  if (!(failure_value > 0 && std::isfinite(failure_value))) {
    return Fail(why, "failure_value = " + Num(failure_value) + " m; must be finite and > 0");
  }
  if (!(tol_x > 0 && std::isfinite(tol_x))) {
    return Fail(why, "tol_x = " + Num(tol_x) + "; must be finite and > 0");
  }
  return true;
}

CmaesStrategy::CmaesStrategy(CmaesStrategyOptions options) : options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("strategy 'cmaes' options: " + why);
}

void CmaesStrategy::DoRun(const SearchProblem& problem, const RunOptions& options,
                          SearchResult* result) const {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = problem.dimension();
  const int budget =
      options.max_evaluations > 0 ? options.max_evaluations : options_.default_max_evaluations;
  // The validity constraints without margin: the validity test itself, as penalties.
  CandidateEvaluator evaluator(problem, {.constraint_margin = 0.0}, result, budget);
  const double f_min = problem.force_min, width = problem.force_max - problem.force_min;

  // Strategy parameters (Hansen's tutorial, Table 1).
  const int lambda = options_.population > 0
                         ? options_.population
                         : 4 + static_cast<int>(std::floor(3.0 * std::log(static_cast<double>(n))));
  const int mu = lambda / 2;
  Eigen::VectorXd weights(mu);
  for (int i = 0; i < mu; ++i) weights[i] = std::log((lambda + 1) / 2.0) - std::log(i + 1.0);
  weights /= weights.sum();
  const double mu_eff = 1.0 / weights.squaredNorm();
  const double c_sigma = (mu_eff + 2) / (n + mu_eff + 5);
  const double d_sigma =
      1 + 2 * std::max(0.0, std::sqrt((mu_eff - 1) / (n + 1)) - 1) + c_sigma;
  const double c_c = (4 + mu_eff / n) / (n + 4 + 2 * mu_eff / n);
  const double c_1 = 2 / ((n + 1.3) * (n + 1.3) + mu_eff);
  const double c_mu =
      std::min(1 - c_1, 2 * (mu_eff - 2 + 1 / mu_eff) / ((n + 2) * (n + 2) + mu_eff));
  const double chi_n = std::sqrt(static_cast<double>(n)) * (1 - 1.0 / (4 * n) + 1.0 / (21.0 * n * n));
  const int stagnation_generations = 10 + static_cast<int>(std::ceil(30.0 * n / lambda));

  std::mt19937_64 rng(options.seed);
  NormalSource normal(&rng);

  // State of one CMA-ES run (reset at a restart).
  Eigen::VectorXd mean, p_sigma, p_c, eigenvalues;
  Eigen::MatrixXd C, B;
  double sigma = 0;
  int generation_in_run = 0, best_generation_in_run = 0;
  double best_fitness_in_run = std::numeric_limits<double>::infinity();
  auto reset = [&]() {
    mean.resize(n);
    for (int d = 0; d < n; ++d) mean[d] = UnitUniform(rng());
    p_sigma = Eigen::VectorXd::Zero(n);
    p_c = Eigen::VectorXd::Zero(n);
    C = Eigen::MatrixXd::Identity(n, n);
    B = Eigen::MatrixXd::Identity(n, n);
    eigenvalues = Eigen::VectorXd::Ones(n);
    sigma = options_.sigma0;
    generation_in_run = 0;
    best_generation_in_run = 0;
    best_fitness_in_run = std::numeric_limits<double>::infinity();
  };
  reset();

  int generations = 0, restarts = 0;
  bool budget_out = false, stopped = false;
  std::string stop_reason;
  for (;;) {
    if (options_.max_generations > 0 && generations >= options_.max_generations) break;
    const int remaining = evaluator.remaining();
    if (remaining < 1) {
      budget_out = true;
      break;
    }
    const int count = std::min(lambda, remaining);
    // Sample: y_k = B D z_k, u_k = m + σ y_k (drawn here, on the calling thread).
    const Eigen::VectorXd sqrt_eigen = eigenvalues.cwiseMax(0.0).cwiseSqrt();
    std::vector<Eigen::VectorXd> ys(count), us(count), decisions(count);
    for (int k = 0; k < count; ++k) {
      Eigen::VectorXd z(n);
      for (int d = 0; d < n; ++d) z[d] = normal();
      ys[k] = B * sqrt_eigen.cwiseProduct(z);
      us[k] = mean + sigma * ys[k];
      decisions[k] = (f_min + width * us[k].cwiseMax(0.0).cwiseMin(1.0).array()).matrix();
    }
    const std::vector<const EvaluatedPoint*> points =
        evaluator.EvaluateBatch(decisions, options.threads);
    ++generations;
    ++generation_in_run;
    GenerationLog log = evaluator.TakeLog();
    log.center = (f_min + width * mean.array()).matrix();
    result->generations.push_back(std::move(log));
    ReportProgress(options, *result, t0, generations, options_.max_generations);
    if (count < lambda) {
      budget_out = true;
      break;
    }

    // Fitness: penalised score (see CmaesStrategyOptions).
    std::vector<double> fitness(count);
    for (int k = 0; k < count; ++k) {
      const EvaluatedPoint* p = points[k];
      double f = options_.failure_value;
      if (p != nullptr && p->converged && std::isfinite(p->objective)) {
        const double violation = p->constraints.cwiseMax(0.0).sum();
        // A candidate refused by a check the penalties do not see (a step check, a robust
        // scenario that did not converge) ranks with the failures, never by its score.
        f = !p->valid && violation == 0
                ? options_.failure_value
                : p->objective + options_.penalty_weight * violation;
      }
      f += options_.bounds_penalty * (us[k] - us[k].cwiseMax(0.0).cwiseMin(1.0)).squaredNorm();
      fitness[k] = f;
    }
    std::vector<int> order(count);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return fitness[a] < fitness[b]; });
    if (fitness[order[0]] < best_fitness_in_run) {
      best_fitness_in_run = fitness[order[0]];
      best_generation_in_run = generation_in_run;
    }

    // Update (Hansen's tutorial, eqs. (41)-(47), c_m = 1).
    Eigen::VectorXd y_w = Eigen::VectorXd::Zero(n);
    for (int i = 0; i < mu; ++i) y_w += weights[i] * ys[order[i]];
    mean += sigma * y_w;
    const Eigen::VectorXd inv_sqrt = sqrt_eigen.cwiseMax(1e-300).cwiseInverse();
    const Eigen::VectorXd c_inv_sqrt_y = B * inv_sqrt.cwiseProduct(B.transpose() * y_w);
    p_sigma = (1 - c_sigma) * p_sigma + std::sqrt(c_sigma * (2 - c_sigma) * mu_eff) * c_inv_sqrt_y;
    const double p_sigma_norm = p_sigma.norm();
    const bool h_sigma =
        p_sigma_norm / std::sqrt(1 - std::pow(1 - c_sigma, 2.0 * generation_in_run)) <
        (1.4 + 2.0 / (n + 1)) * chi_n;
    p_c = (1 - c_c) * p_c + (h_sigma ? std::sqrt(c_c * (2 - c_c) * mu_eff) : 0.0) * y_w;
    Eigen::MatrixXd rank_mu = Eigen::MatrixXd::Zero(n, n);
    for (int i = 0; i < mu; ++i) rank_mu += weights[i] * ys[order[i]] * ys[order[i]].transpose();
    const double delta_h = h_sigma ? 0.0 : c_c * (2 - c_c);
    C = (1 - c_1 - c_mu + c_1 * delta_h) * C + c_1 * p_c * p_c.transpose() + c_mu * rank_mu;
    C = 0.5 * (C + C.transpose());
    sigma *= std::exp((c_sigma / d_sigma) * (p_sigma_norm / chi_n - 1));
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(C);
    B = eigen.eigenvectors();
    eigenvalues = eigen.eigenvalues();

    // Stopping / restart tests.
    std::string reason;
    const double max_std = sigma * std::sqrt(std::max(C.diagonal().maxCoeff(), 0.0));
    const double condition = eigenvalues.maxCoeff() / std::max(eigenvalues.minCoeff(), 1e-300);
    if (!(max_std >= options_.tol_x)) {
      reason = "step size below tol_x";
    } else if (!(condition <= 1e14)) {
      reason = "covariance condition number above 1e14";
    } else if (generation_in_run - best_generation_in_run >= stagnation_generations) {
      reason = "no improvement for " + std::to_string(stagnation_generations) + " generations";
    } else if (!mean.allFinite() || !std::isfinite(sigma)) {
      reason = "non-finite state";
    }
    if (!reason.empty()) {
      stop_reason = reason;
      if (!options_.restarts) {
        stopped = true;
        break;
      }
      ++restarts;
      reset();
    }
  }

  result->termination = budget_out ? SearchTermination::kBudgetExhausted
                        : stopped  ? SearchTermination::kConverged
                                   : SearchTermination::kCompleted;
  std::ostringstream os;
  os.precision(6);
  os << generations << " generations of " << lambda << " samples (mu " << mu << ", sigma0 "
     << options_.sigma0 << " of the force range), " << restarts
     << (restarts == 1 ? " restart" : " restarts");
  if (!stop_reason.empty()) os << " (last: " << stop_reason << ")";
  if (budget_out) os << ", stopped by the budget of " << budget << " solves";
  if (evaluator.num_constraints() > 0) {
    os << "; constraints as the penalty " << options_.penalty_weight << " x total violation";
  }
  if (result->found()) os << "; best score " << result->best.evaluation.score << " m";
  result->message = os.str();
}

}  // namespace tensegrity
