// The registry of search strategies: an explicit table from name to factory (no
// self-registration, which static linking drops). Names are what flags and JSON use.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "search/cmaes_strategy.h"
#include "search/ipopt_strategy.h"
#include "search/monte_carlo_evolution.h"
#include "search/nlopt_strategy.h"
#include "search/strategy.h"

namespace tensegrity {

// Options of every strategy the registry can build; MakeStrategy reads the member of the
// strategy it builds and ignores the others.
struct StrategyConfig {
  MonteCarloEvolutionOptions evolution;  // for "evolution" (the paper's Sects. 3-4)
  IpoptStrategyOptions ipopt;             // for "ipopt" (needs TENSEGRITY_WITH_IPOPT)
  CmaesStrategyOptions cmaes;                     // for "cmaes" (search/cmaes_strategy.h)
  NloptStrategyOptions nlopt;  // for every "nlopt:<ALG>" (needs TENSEGRITY_WITH_NLOPT)
};

// A factory of a user's strategy: builds it from the shared configuration (which it may ignore).
using StrategyFactory = std::function<std::unique_ptr<Strategy>(const StrategyConfig& config)>;

// Adds a user's strategy to the registry under `name`, so that MakeStrategy, StrategyNames and
// StrategyDescription (and so the conformance suite and every tool built on them) know it. An
// explicit call (no self-registration, which static linking drops), typically at the start of
// main(); thread-safe. Throws std::invalid_argument when `name` is empty, contains whitespace, is
// already registered (built-in names included), or `factory` is empty.
// See examples/custom_strategy.cc.
void RegisterStrategy(const std::string& name, const std::string& description,
                      StrategyFactory factory);

// Builds the strategy called `name` (one of StrategyNames()) with its options from `config`.
// Throws std::invalid_argument for an unknown name (the message lists the valid ones) or for
// options the strategy refuses (the message names the field, value and rule).
std::unique_ptr<Strategy> MakeStrategy(const std::string& name, const StrategyConfig& config = {});

// The registered names: the built-in table's order ("evolution", ...), then the user's strategies
// in the order they were registered; for --help and conformance tests.
std::vector<std::string> StrategyNames();

// One line describing the strategy `name`, for --help; throws std::invalid_argument like
// MakeStrategy for an unknown name.
std::string StrategyDescription(const std::string& name);

}  // namespace tensegrity
