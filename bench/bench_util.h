// Helpers shared by the benchmark binaries in bench/: order statistics that are defined on
// empty input (NaN), comma-separated flag lists, JSON numbers, and the main() wrapper of the
// driver benchmarks.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tensegrity::bench {

// The q-quantile of `values`, q in [0, 1], by linear interpolation between the order statistics
// (q = 0.5 is the usual median: the mean of the two middle values for an even count); NaN for
// no values.
inline double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const double position = q * static_cast<double>(values.size() - 1);
  const std::size_t below = static_cast<std::size_t>(std::floor(position));
  const std::size_t above = std::min(below + 1, values.size() - 1);
  return values[below] + (position - static_cast<double>(below)) * (values[above] - values[below]);
}

// Quantile(values, 0.5); NaN for no values.
inline double Median(std::vector<double> values) { return Quantile(std::move(values), 0.5); }

// The smallest value with at least `fraction` of `values` at or below it (nearest rank; a value
// of the sample, unlike Quantile); NaN for no values.
inline double NearestRankPercentile(std::vector<double> values, double fraction) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const std::size_t rank = static_cast<std::size_t>(std::ceil(fraction * static_cast<double>(values.size())));
  return values[std::clamp<std::size_t>(rank, 1, values.size()) - 1];
}

// The non-empty items of a comma-separated list ("a,,b" → {"a", "b"}).
inline std::vector<std::string> Split(const std::string& list) {
  std::vector<std::string> out;
  std::stringstream stream(list);
  std::string item;
  while (std::getline(stream, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// A double as JSON: null for NaN and infinities (as the result files write them).
inline nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

// Writes `document` to `path` (indented, one trailing newline) and says so on stdout; throws
// std::runtime_error when the file cannot be written.
inline void WriteJsonReport(const std::string& path, const nlohmann::json& document) {
  std::ofstream out(path);
  out << document.dump(2) << "\n";
  if (!out) throw std::runtime_error("cannot write '" + path + "'");
  std::printf("wrote %s\n", path.c_str());
}

// The flag loop of a driver benchmark: calls handle(flag, value) for argv[1], argv[2], ..., where
// value() consumes and returns the next argument (throwing std::invalid_argument "<flag>: needs a
// value" when there is none). `handle` returns false for a flag it does not know, which throws
// std::invalid_argument "unknown flag '<flag>'; see the usage at the top of <usage_file>".
template <typename Handle>
void ForEachFlag(int argc, char** argv, const std::string& usage_file, Handle handle) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(flag + ": needs a value");
      return argv[++i];
    };
    if (!handle(flag, value)) {
      throw std::invalid_argument("unknown flag '" + flag + "'; see the usage at the top of " + usage_file);
    }
  }
}

// main() of a driver benchmark: runs `run(argc, argv)` and turns an exception into a message
// "<name>: <what>" on stderr and exit status 2 (bad flags or input, as the tensegrity CLI).
template <typename Run>
int RunMain(const char* name, Run run, int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", name, e.what());
    return 2;
  }
}

}  // namespace tensegrity::bench
