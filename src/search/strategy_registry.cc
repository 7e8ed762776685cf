#include "search/strategy_registry.h"

#include <algorithm>
#include <cctype>
#include <mutex>
#include <optional>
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

// The strategies added by RegisterStrategy, after the built-in table.
struct UserStrategy {
  std::string name;
  std::string summary;
  StrategyFactory make;
};
std::mutex& UserStrategiesMutex() {
  static std::mutex mutex;
  return mutex;
}
std::vector<UserStrategy>& UserStrategies() {
  static std::vector<UserStrategy> strategies;
  return strategies;
}

std::string JoinedNames() {
  std::string joined;
  for (const std::string& name : StrategyNames()) {
    if (!joined.empty()) joined += ", ";
    joined += name;
  }
  return joined;
}

// The user's strategy called `name`, copied out under the lock; nullopt when there is none.
std::optional<UserStrategy> FindUserStrategy(const std::string& name) {
  std::lock_guard<std::mutex> lock(UserStrategiesMutex());
  for (const UserStrategy& entry : UserStrategies()) {
    if (entry.name == name) return entry;
  }
  return std::nullopt;
}

std::unique_ptr<Strategy> Checked(const std::string& name, std::unique_ptr<Strategy> strategy) {
  if (!strategy) throw std::invalid_argument("strategy '" + name + "': its factory returned null");
  std::string why;
  if (!strategy->IsValid(&why)) {
    throw std::invalid_argument("strategy '" + name + "' options: " + why);
  }
  return strategy;
}

}  // namespace

void RegisterStrategy(const std::string& name, const std::string& description,
                      StrategyFactory factory) {
  if (name.empty() || std::any_of(name.begin(), name.end(), [](unsigned char c) {
        return std::isspace(c) != 0;
      })) {
    throw std::invalid_argument("RegisterStrategy: name '" + name +
                                "'; must be non-empty and without whitespace");
  }
  if (!factory) {
    throw std::invalid_argument("RegisterStrategy: strategy '" + name + "': factory is empty");
  }
  std::lock_guard<std::mutex> lock(UserStrategiesMutex());
  const bool built_in = std::any_of(std::begin(kStrategies), std::end(kStrategies),
                                    [&](const StrategyEntry& entry) { return name == entry.name; });
  const bool registered =
      std::any_of(UserStrategies().begin(), UserStrategies().end(),
                  [&](const UserStrategy& entry) { return name == entry.name; });
  if (built_in || registered) {
    throw std::invalid_argument("RegisterStrategy: strategy '" + name +
                                "' is already registered; names must be unique");
  }
  UserStrategies().push_back({name, description, std::move(factory)});
}

std::unique_ptr<Strategy> MakeStrategy(const std::string& name, const StrategyConfig& config) {
  for (const StrategyEntry& entry : kStrategies) {
    if (name == entry.name) return Checked(name, entry.make(config));
  }
  if (std::optional<UserStrategy> user = FindUserStrategy(name)) {
    return Checked(name, user->make(config));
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
  std::lock_guard<std::mutex> lock(UserStrategiesMutex());
  for (const UserStrategy& entry : UserStrategies()) names.push_back(entry.name);
  return names;
}

std::string StrategyDescription(const std::string& name) {
  for (const StrategyEntry& entry : kStrategies) {
    if (name == entry.name) return entry.summary;
  }
  if (std::optional<UserStrategy> user = FindUserStrategy(name)) return user->summary;
  throw std::invalid_argument("strategy '" + name + "': unknown; must be one of: " +
                              JoinedNames());
}

}  // namespace tensegrity
