// Fingerprints of every registered strategy (and the Ipopt simultaneous formulation) on the
// six-strut ball, recorded from the code before the one-evaluator redesign of src/search/
// (issue 9): the exact best score (bit pattern), the number of equilibrium solves and the sum of
// the best forces, on one and on two threads. A refactoring of the search stack must leave every
// value unchanged; do not edit a pinned value to make this test pass.
#include <bit>
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "formfind/structure.h"
#include "optim/newton_solver.h"
#include "search/strategy_registry.h"

namespace tensegrity {
namespace {

struct Fingerprint {
  const char* strategy;     // registry name; "ipopt/simultaneous" for the second formulation
  int threads;
  std::uint64_t best_score;  // bit pattern of result.best.evaluation.score
  int evaluations;
  std::uint64_t forces_sum;  // bit pattern of result.best.forces.sum()
};

// Recorded on main at 06b6b78 (before the redesign), Release build (GCC 12, x86-64).
constexpr Fingerprint kPinned[] = {
    {"evolution", 1, 0x3f9cf52b1d4dadf4u, 120, 0x408109979776d89cu},  // 0.028278993285693901
    {"evolution", 2, 0x3f9cf52b1d4dadf4u, 120, 0x408109979776d89cu},  // 0.028278993285693901
    {"ipopt", 1, 0xbfb07e76b3f2ffa8u, 120, 0x407e8c087f8064adu},  // -0.064429682667649701
    {"ipopt", 2, 0xbfb07e76b3f2ffa8u, 120, 0x407e8c087f8064adu},  // -0.064429682667649701
    {"cmaes", 1, 0x3fa7418874c5b154u, 120, 0x4081c5df42e316b6u},  // 0.045421852354453535
    {"cmaes", 2, 0x3fa7418874c5b154u, 120, 0x4081c5df42e316b6u},  // 0.045421852354453535
    {"nlopt:LD_SLSQP", 1, 0xbfabdbdf7d90b201u, 120, 0x407f3c869e050e84u},  // -0.054411872937951251
    {"nlopt:LD_SLSQP", 2, 0xbfabdbdf7d90b201u, 120, 0x407f3c869e050e84u},  // -0.054411872937951251
    {"nlopt:LD_MMA", 1, 0xbfb20572c4f3232du, 120, 0x407dd3c14792fbcau},  // -0.070395634730755233
    {"nlopt:LD_MMA", 2, 0xbfb20572c4f3232du, 120, 0x407dd3c14792fbcau},  // -0.070395634730755233
    {"nlopt:LD_CCSAQ", 1, 0xbfb20ebba553ea93u, 120, 0x407de4928bbf4b3du},  // -0.070537307608825636
    {"nlopt:LD_CCSAQ", 2, 0xbfb20ebba553ea93u, 120, 0x407de4928bbf4b3du},  // -0.070537307608825636
    {"nlopt:LN_COBYLA", 1, 0xbfaa0a45963e2f1cu, 120, 0x407fbbc7f42945ebu},  // -0.050859617796133544
    {"nlopt:LN_COBYLA", 2, 0xbfaa0a45963e2f1cu, 120, 0x407fbbc7f42945ebu},  // -0.050859617796133544
    {"nlopt:LN_BOBYQA", 1, 0xbfb94c247fbb631du, 120, 0x407e4e67a81b5f6cu},  // -0.098818093475881288
    {"nlopt:LN_BOBYQA", 2, 0xbfb94c247fbb631du, 120, 0x407e4e67a81b5f6cu},  // -0.098818093475881288
    {"ipopt/simultaneous", 1, 0xbfd1619a35338428u, 120, 0x4072bc61119be670u},  // -0.27158217616494307
    {"ipopt/simultaneous", 2, 0xbfd1619a35338428u, 120, 0x4072bc61119be670u},  // -0.27158217616494307
};

SearchProblem FingerprintProblem() {
  SearchProblem problem;
  problem.structure = std::make_shared<const Structure>(SixStrutBall());
  problem.solver = std::make_shared<const NewtonSolver>();
  problem.validity.min_rod_clearance = 0.005;  // 5 mm between rod surfaces
  return problem;
}

std::unique_ptr<Strategy> Make(const std::string& name) {
  StrategyConfig config;
  if (name == "ipopt/simultaneous") {
    config.ipopt.formulation = IpoptFormulation::kSimultaneous;
    return MakeStrategy("ipopt", config);
  }
  return MakeStrategy(name, config);
}

std::vector<std::string> Names() {
  std::vector<std::string> names = StrategyNames();
  names.push_back("ipopt/simultaneous");
  return names;
}

bool Buildable(const std::string& name) {
  try {
    Make(name);
    return true;
  } catch (const std::invalid_argument&) {
    return false;
  }
}

constexpr int kBudget = 120;
constexpr std::uint64_t kSeed = 5;

TEST(StrategyFingerprint, EveryStrategyGivesThePinnedBestScoreSolvesAndForces) {
  const SearchProblem problem = FingerprintProblem();
  int checked = 0;
  for (const std::string& name : Names()) {
    if (!Buildable(name)) continue;
    for (int threads : {1, 2}) {
      const SearchResult r =
          Make(name)->Run(problem, {.seed = kSeed, .threads = threads, .max_evaluations = kBudget});
      ASSERT_TRUE(r.found()) << name << ": " << r.BriefReport();
      const std::uint64_t score = std::bit_cast<std::uint64_t>(r.best.evaluation.score);
      const std::uint64_t sum = std::bit_cast<std::uint64_t>(r.best.forces.sum());
      // The line to pin, printed for a deliberate re-recording (never to make this test pass).
      std::printf("    {\"%s\", %d, 0x%016" PRIx64 "u, %d, 0x%016" PRIx64 "u},  // %.17g\n",
                  name.c_str(), threads, score, r.evaluations, sum, r.best.evaluation.score);
      const Fingerprint* pinned = nullptr;
      for (const Fingerprint& f : kPinned) {
        if (name == f.strategy && threads == f.threads) pinned = &f;
      }
      if (pinned == nullptr) {
        ADD_FAILURE() << name << " on " << threads << " threads has no pinned value";
        continue;
      }
      EXPECT_EQ(score, pinned->best_score) << name << ", " << threads << " threads";
      EXPECT_EQ(r.evaluations, pinned->evaluations) << name << ", " << threads << " threads";
      EXPECT_EQ(sum, pinned->forces_sum) << name << ", " << threads << " threads";
      ++checked;
    }
  }
  EXPECT_GE(checked, 2);  // the evolution and CMA-ES are always built
}

}  // namespace
}  // namespace tensegrity
