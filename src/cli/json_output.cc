#include "cli/json_output.h"

#include <cmath>
#include <sstream>

namespace tensegrity::cli {

std::string SamplesCsv(const SearchResult& result) {
  std::ostringstream os;
  os.precision(17);
  os << "generation,sample,score,converged,valid";
  int width = 0;
  for (const GenerationLog& g : result.generations) {
    if (!g.forces.empty()) width = static_cast<int>(g.forces.front().size());
  }
  for (int i = 0; i < width; ++i) os << ",f" << i;
  os << "\n";
  for (size_t k = 0; k < result.generations.size(); ++k) {
    const GenerationLog& g = result.generations[k];
    for (size_t i = 0; i < g.scores.size(); ++i) {
      const double s = g.scores[i];
      os << k + 1 << "," << i + 1 << ",";
      if (std::isfinite(s)) os << s;
      os << "," << (std::isfinite(s) ? 1 : 0) << "," << (i < g.valid.size() && g.valid[i] ? 1 : 0);
      if (i < g.forces.size()) {
        for (Eigen::Index j = 0; j < g.forces[i].size(); ++j) os << "," << g.forces[i][j];
      }
      os << "\n";
    }
  }
  return os.str();
}

}  // namespace tensegrity::cli
