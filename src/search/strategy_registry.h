// The registry of search strategies: an explicit table from name to factory (no
// self-registration, which static linking drops). Names are what flags and JSON use.
#pragma once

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

// Builds the strategy called `name` (one of StrategyNames()) with its options from `config`.
// Throws std::invalid_argument for an unknown name (the message lists the valid ones) or for
// options the strategy refuses (the message names the field, value and rule).
std::unique_ptr<Strategy> MakeStrategy(const std::string& name, const StrategyConfig& config = {});

// The registered names, in table order ("evolution", ...), for --help and conformance tests.
std::vector<std::string> StrategyNames();

// One line describing the strategy `name`, for --help; throws std::invalid_argument like
// MakeStrategy for an unknown name.
std::string StrategyDescription(const std::string& name);

}  // namespace tensegrity
