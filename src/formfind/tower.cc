#include "formfind/tower.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include "formfind/internal/format.h"

namespace tensegrity {
namespace {

using internal::FieldChecks;

}  // namespace

bool TowerOptions::IsValid(std::string* why) const {
  return FieldChecks()
      .AtLeast("num_stages", num_stages, 1)
      .AtLeast("num_struts", num_struts, 3)
      .Positive("radius", radius, "m")
      .Positive("height", height, "m")
      .Check(std::isfinite(overlap) && overlap >= 0 && overlap < height, "overlap", overlap, "m",
             "finite and in [0, height)")
      .Check(std::isfinite(rest_length_ratio) && rest_length_ratio > 0 && rest_length_ratio <= 1,
             "rest_length_ratio", rest_length_ratio, "", "in (0, 1]")
      .NonNegative("stiffness", stiffness, "N/m")
      .Positive("rod_mass", rod_mass, "kg")
      .NonNegative("rod_radius", rod_radius, "m")
      .Passed(why);
}

Structure PrismTower(const TowerOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("tower: " + why);
  const int n = options.num_struts, k = options.num_stages;
  Positions x(3, 2 * n * k);
  std::vector<std::string> names(2 * n * k);
  auto bottom = [&](int s, int i) { return 2 * n * s + (i % n); };
  auto top = [&](int s, int i) { return 2 * n * s + n + (i % n); };
  for (int s = 0; s < k; ++s) {
    const double z0 = s * (options.height - options.overlap);
    for (int i = 0; i < n; ++i) {
      const double angle = 2.0 * M_PI * i / n + s * M_PI / n;
      const double cx = options.radius * std::cos(angle), cy = options.radius * std::sin(angle);
      x.col(bottom(s, i)) << cx, cy, z0;
      x.col(top(s, i)) << cx, cy, z0 + options.height;
      names[bottom(s, i)] = std::to_string(s) + ".b" + std::to_string(i);
      names[top(s, i)] = std::to_string(s) + ".t" + std::to_string(i);
    }
  }
  auto length = [&](int a, int b) { return (x.col(b) - x.col(a)).norm(); };
  std::vector<Rod> rods;
  std::vector<Cable> cables;
  auto add_cable = [&](int a, int b) {
    cables.push_back({.node_a = a, .node_b = b,
                      .rest_length = options.rest_length_ratio * length(a, b),
                      .stiffness = options.stiffness});
  };
  for (int s = 0; s < k; ++s) {
    for (int i = 0; i < n; ++i) {
      const int a = bottom(s, i), b = top(s, i + 1);
      rods.push_back({.node_a = a, .node_b = b, .length = length(a, b), .mass = options.rod_mass,
                      .radius = options.rod_radius});
    }
    for (int i = 0; i < n; ++i) add_cable(bottom(s, i), bottom(s, i + 1));
    for (int i = 0; i < n; ++i) add_cable(top(s, i), top(s, i + 1));
    for (int i = 0; i < n; ++i) add_cable(bottom(s, i), top(s, i));
    if (s > 0) {
      for (int i = 0; i < n; ++i) {
        add_cable(bottom(s, i), top(s - 1, i));
        add_cable(bottom(s, i), top(s - 1, i + 1));
      }
    }
  }
  return Structure(std::move(names), std::move(x), std::move(rods), std::move(cables));
}

}  // namespace tensegrity
