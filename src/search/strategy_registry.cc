#include "search/strategy_registry.h"

#include <stdexcept>

namespace tensegrity {
namespace {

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
