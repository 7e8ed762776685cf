// The batch kernel (formfind/internal/dr_batch_kernel.h: many equilibria of one structure at
// once, one per lane) against the single-equilibrium kernel, and DynamicRelaxationBatch against
// DynamicRelaxation.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "formfind/dynamic_relaxation.h"
#include "formfind/internal/dr_problem.h"
#include "formfind/internal/dr_relax.h"
#include "formfind/statics.h"
#include "formfind/structure.h"

namespace tensegrity {
namespace {

using dr_internal::KernelIsa;

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool SameBits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
}

// Forces in [0, 45) N (Table 1's actuator range) from mt19937's raw output.
std::vector<Eigen::VectorXd> Forces(int count, int num_cables, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<Eigen::VectorXd> forces(count, Eigen::VectorXd(num_cables));
  for (Eigen::VectorXd& f : forces) {
    for (int c = 0; c < num_cables; ++c) f[c] = 45.0 * (rng() / 4294967296.0);
  }
  return forces;
}

// Every instruction-set copy's batch kernel gives each equilibrium the single kernel's outcome
// and positions bit for bit, on any thread count (a thread's share of 8 or more fills the
// widest copy's lanes, with a tail; a smaller share is solved one at a time): with and without
// back-step, with an iteration cap that stops about half of them (so lanes end at different
// iterations, some by the cap), with a time step that diverges, and on a structure of odd counts
// (3-prism).
TEST(DynamicRelaxationBatch, EveryEquilibriumOfTheBatchKernelIsTheSingleKernelsBitForBit) {
  const Structure ball = SixStrutBall();
  const Structure prism = RegularPrism({.num_struts = 3});
  struct Case {
    const Structure* structure;
    DynamicRelaxationOptions options;
    int count;
  };
  const std::vector<Case> cases = {
      {&ball, {}, 19},  // converged: 730-1,120 iterations
      {&ball, {.back_step = true}, 17},
      {&ball, {.max_iterations = 890}, 17},  // about half cut by the cap
      {&ball, {.max_iterations = 870, .back_step = true}, 17},
      {&ball, {.time_step = 0.1}, 9},  // diverges
      {&prism, {.residual_tolerance = 1e-6}, 17},
  };
  int converged = 0, capped = 0, diverged = 0;
  for (const Case& c : cases) {
    const std::string what_case = "case " + std::to_string(&c - cases.data());
    const std::vector<Eigen::VectorXd> forces =
        Forces(c.count, c.structure->num_cables(), 17 + static_cast<unsigned>(&c - cases.data()));
    std::vector<const double*> pointers;
    for (const Eigen::VectorXd& f : forces) pointers.push_back(f.data());
    Positions start = c.structure->initial_positions();
    ProjectOntoRodLengths(*c.structure, &start);
    const SolveControl control;
    std::vector<dr_internal::Outcome> single(c.count);
    std::vector<Positions> single_positions(c.count);
    for (int k = 0; k < c.count; ++k) {
      single[k] =
          dr_internal::RelaxProblem(dr_internal::Flatten(*c.structure, forces[k]), c.options, start,
                                    control, nullptr, &single_positions[k], KernelIsa::kBaseline);
      converged += single[k].termination == EquilibriumTermination::kConverged;
      capped += single[k].termination == EquilibriumTermination::kMaxIterations;
      diverged += single[k].termination == EquilibriumTermination::kDiverged;
    }
    for (KernelIsa isa : {KernelIsa::kBaseline, KernelIsa::kAvx2, KernelIsa::kAvx512}) {
      if (!dr_internal::KernelIsaAvailable(isa)) continue;
      for (int threads : {1, 2}) {
        const dr_internal::Problem problem = dr_internal::Flatten(*c.structure, forces[0]);
        std::vector<dr_internal::Outcome> outcomes;
        std::vector<Positions> positions;
        dr_internal::RelaxBatch(problem, c.options, start, pointers, control, threads, &outcomes,
                                &positions, isa);
        ASSERT_EQ(outcomes.size(), forces.size());
        for (int k = 0; k < c.count; ++k) {
          const std::string what = what_case + ", " + dr_internal::ToString(isa) + ", " +
                                   std::to_string(threads) + " threads, equilibrium " +
                                   std::to_string(k);
          const dr_internal::Outcome& batch = outcomes[k];
          EXPECT_EQ(batch.termination, single[k].termination) << what;
          EXPECT_EQ(batch.iterations, single[k].iterations) << what;
          EXPECT_EQ(batch.energy_peaks, single[k].energy_peaks) << what;
          EXPECT_TRUE(SameBits(batch.residual, single[k].residual)) << what;
          EXPECT_TRUE(SameBits(batch.max_rod_error, single[k].max_rod_error)) << what;
          EXPECT_TRUE(SameBits(positions[k], single_positions[k])) << what;
        }
      }
    }
  }
  // The cases cover every way a lane ends.
  EXPECT_GT(converged, 20);
  EXPECT_GT(capped, 5);
  EXPECT_EQ(diverged, 9);
}

void ExpectSameResult(const EquilibriumResult& a, const EquilibriumResult& b,
                      const std::string& what) {
  EXPECT_EQ(a.termination, b.termination) << what;
  EXPECT_EQ(a.message, b.message) << what;
  EXPECT_TRUE(SameBits(a.positions, b.positions)) << what;
  EXPECT_EQ(a.iterations, b.iterations) << what;
  EXPECT_EQ(a.energy_peaks, b.energy_peaks) << what;
  EXPECT_TRUE(SameBits(a.residual, b.residual)) << what;
  EXPECT_TRUE(SameBits(a.max_rod_length_error, b.max_rod_length_error)) << what;
  EXPECT_TRUE(SameBits(a.max_rod_length_error_during_run, b.max_rod_length_error_during_run))
      << what;
  EXPECT_TRUE(SameBits(a.cable_lengths, b.cable_lengths)) << what;
  EXPECT_TRUE(SameBits(a.cable_tensions, b.cable_tensions)) << what;
  EXPECT_TRUE(SameBits(a.rod_compressions, b.rod_compressions)) << what;
  EXPECT_EQ(a.trace.has_value(), b.trace.has_value()) << what;
}

// Solve() on the batch solver gives DynamicRelaxation's result (every field but the wall time)
// for the batch's actuations, a repeated one included, and solves anything else itself: another
// actuation, another start, a trace; also for options the batch kernel does not handle.
TEST(DynamicRelaxationBatch, SolvesAsDynamicRelaxationForEveryActuationAndEveryOtherInput) {
  const auto ball = std::make_shared<const Structure>(SixStrutBall());
  std::vector<Eigen::VectorXd> forces = Forces(6, ball->num_cables(), 5);
  forces.push_back(forces[2]);  // a repeated actuation
  for (const DynamicRelaxationOptions& options :
       {DynamicRelaxationOptions{},
        DynamicRelaxationOptions{.rod_constraint = RodConstraint::kPaper},
        DynamicRelaxationOptions{.back_step = true, .mass_scheme = MassScheme::kStiffness}}) {
    const DynamicRelaxation single(options);
    const DynamicRelaxationBatch batch(options, ball, forces, 2);
    EXPECT_EQ(batch.Name(), "dr");
    EXPECT_GT(batch.batch_wall_time_s(), 0);
    const std::string scheme =
        std::string(ToString(options.rod_constraint)) + ", " + ToString(options.mass_scheme);
    for (std::size_t k = 0; k < forces.size(); ++k) {
      ExpectSameResult(batch.Solve(*ball, forces[k]), single.Solve(*ball, forces[k]),
                       scheme + ", actuation " + std::to_string(k));
    }
    const Eigen::VectorXd other = Forces(1, ball->num_cables(), 99)[0];
    ExpectSameResult(batch.Solve(*ball, other), single.Solve(*ball, other), scheme + ", other");
    Positions start = ball->initial_positions();
    start(0, 0) += 0.01;
    ExpectSameResult(batch.Solve(*ball, forces[0], {.start = start}),
                     single.Solve(*ball, forces[0], {.start = start}), scheme + ", other start");
    const EquilibriumResult traced = batch.Solve(*ball, forces[1], {.record_trace = true});
    ExpectSameResult(traced, single.Solve(*ball, forces[1], {.record_trace = true}),
                     scheme + ", trace");
    EXPECT_TRUE(traced.trace.has_value());
    const Structure copy = *ball;  // another structure object: solved, not looked up
    ExpectSameResult(batch.Solve(copy, forces[3]), single.Solve(copy, forces[3]),
                     scheme + ", structure copy");
  }
}

TEST(DynamicRelaxationBatch, RefusesAnInvalidActuationNamingItsIndex) {
  const auto ball = std::make_shared<const Structure>(SixStrutBall());
  std::vector<Eigen::VectorXd> forces = Forces(3, ball->num_cables(), 1);
  forces[1][4] = std::numeric_limits<double>::quiet_NaN();
  try {
    DynamicRelaxationBatch({}, ball, forces);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("actuation 1"), std::string::npos) << error.what();
  }
  EXPECT_THROW(DynamicRelaxationBatch({}, nullptr, {}), std::invalid_argument);
  EXPECT_THROW(DynamicRelaxationBatch({}, ball, {}, 0), std::invalid_argument);
  EXPECT_THROW(DynamicRelaxationBatch({.time_step = -1}, ball, {}), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
