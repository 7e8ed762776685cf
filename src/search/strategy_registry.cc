#include "search/strategy_registry.h"

#include <stdexcept>


namespace tensegrity {
namespace {

// The factory of "nlopt:<algorithm>", or the fix-it message in a build without NLopt.
std::unique_ptr<Strategy> MakeNlopt(const char* algorithm, const StrategyConfig& config) {
#ifdef TENSEGRITY_WITH_NLOPT
  return std::make_unique<NloptStrategy>(NloptAlgorithmFromString(algorithm), config.nlopt);
#else
  (void)config;
  throw std::invalid_argument(std::string("strategy 'nlopt:") + algorithm +
                              "' needs NLopt; configure with -DTENSEGRITY_WITH_NLOPT=ON");
#endif
}

struct StrategyEntry {
  const char* name;
  const char* summary;  // one line for --help
  std::unique_ptr<Strategy> (*make)(const StrategyConfig& config);
};

// The table. A strategy whose backend was not compiled in stays listed with a factory that
// throws a fix-it message, so that the name is never silently unknown.
const StrategyEntry kStrategies[] = {
    {"evolution", "the paper's multi-step Monte Carlo evolution (Sects. 3-4)",
     [](const StrategyConfig& config) -> std::unique_ptr<Strategy> {
       return std::make_unique<MonteCarloEvolution>(config.evolution);
     }},
    {"ipopt", "Ipopt on smooth (face, edge) sub-problems with exact implicit gradients",
     [](const StrategyConfig& config) -> std::unique_ptr<Strategy> {
#ifdef TENSEGRITY_WITH_IPOPT
       return std::make_unique<IpoptStrategy>(config.ipopt);
#else
       (void)config;
       throw std::invalid_argument(
           "strategy 'ipopt' needs Ipopt; configure with -DTENSEGRITY_WITH_IPOPT=ON");
#endif
     }},
    {"cmaes", "CMA-ES on the penalised score, generations solved in parallel",
     [](const StrategyConfig& config) -> std::unique_ptr<Strategy> {
       return std::make_unique<CmaesStrategy>(config.cmaes);
     }},
    {"nlopt:LD_SLSQP", "NLopt SLSQP on (face, edge) sub-problems, exact gradients, multi-start",
     [](const StrategyConfig& config) { return MakeNlopt("LD_SLSQP", config); }},
    {"nlopt:LD_MMA", "NLopt MMA on (face, edge) sub-problems, exact gradients, multi-start",
     [](const StrategyConfig& config) { return MakeNlopt("LD_MMA", config); }},
    {"nlopt:LD_CCSAQ", "NLopt CCSAQ on (face, edge) sub-problems, exact gradients, multi-start",
     [](const StrategyConfig& config) { return MakeNlopt("LD_CCSAQ", config); }},
    {"nlopt:LN_COBYLA", "NLopt COBYLA on (face, edge) sub-problems, derivative-free, multi-start",
     [](const StrategyConfig& config) { return MakeNlopt("LN_COBYLA", config); }},
    {"nlopt:LN_BOBYQA",
     "NLopt BOBYQA on (face, edge) sub-problems, derivative-free, constraints as a penalty",
     [](const StrategyConfig& config) { return MakeNlopt("LN_BOBYQA", config); }},
};

std::string JoinedNames() {
  std::string joined;
  for (const StrategyEntry& entry : kStrategies) {
    if (!joined.empty()) joined += ", ";
    joined += entry.name;
  }
  return joined;
}

}  // namespace

std::unique_ptr<Strategy> MakeStrategy(const std::string& name, const StrategyConfig& config) {
  for (const StrategyEntry& entry : kStrategies) {
    if (name != entry.name) continue;
    std::unique_ptr<Strategy> strategy = entry.make(config);
    std::string why;
    if (!strategy->IsValid(&why)) {
      throw std::invalid_argument("strategy '" + name + "' options: " + why);
    }
    return strategy;
  }
  if (name.rfind("nlopt:", 0) == 0) {
    std::string algorithms;
    for (const StrategyEntry& entry : kStrategies) {
      const std::string entry_name = entry.name;
      if (entry_name.rfind("nlopt:", 0) != 0) continue;
      algorithms += (algorithms.empty() ? "" : ", ") + entry_name.substr(6);
    }
    throw std::invalid_argument("strategy '" + name + "': unknown NLopt algorithm '" +
                                name.substr(6) + "'; supported: " + algorithms);
  }
  throw std::invalid_argument("strategy '" + name + "': unknown; must be one of: " +
                              JoinedNames());
}

std::vector<std::string> StrategyNames() {
  std::vector<std::string> names;
  for (const StrategyEntry& entry : kStrategies) names.emplace_back(entry.name);
  return names;
}

std::string StrategyDescription(const std::string& name) {
  for (const StrategyEntry& entry : kStrategies) {
    if (name == entry.name) return entry.summary;
  }
  throw std::invalid_argument("strategy '" + name + "': unknown; must be one of: " +
                              JoinedNames());
}

}  // namespace tensegrity
