#include "formfind/structure.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "formfind/internal/format.h"

namespace tensegrity {
namespace {

using internal::FieldChecks;
using internal::FormatNumber;

[[noreturn]] void Fail(const std::string& message) { throw std::invalid_argument(message); }

}  // namespace

Structure::Structure(std::vector<std::string> names, Positions initial_positions,
                     std::vector<Rod> rods, std::vector<Cable> cables, MassModel mass_model)
    : names_(std::move(names)),
      initial_positions_(std::move(initial_positions)),
      rods_(std::move(rods)),
      cables_(std::move(cables)),
      mass_model_(std::move(mass_model)) {
  const int n = num_nodes();
  if (names_.empty()) {
    for (int i = 0; i < n; ++i) names_.push_back("n" + std::to_string(i));
  }
  Validate();
  rod_of_node_.assign(n, -1);
  for (int r = 0; r < num_rods(); ++r) {
    rod_of_node_[rods_[r].node_a] = r;
    rod_of_node_[rods_[r].node_b] = r;
  }
  DeriveClosedFaces();
}

void Structure::Validate() const {
  const int n = num_nodes();
  if (n == 0) Fail("structure: no nodes; a tensegrity needs at least one rod (two nodes)");
  if (static_cast<int>(names_.size()) != n) {
    Fail("structure: " + std::to_string(names_.size()) + " node names for " + std::to_string(n) +
         " nodes; must be one name per node");
  }
  std::set<std::string> seen_names;
  for (int i = 0; i < n; ++i) {
    if (names_[i].empty()) Fail("node " + std::to_string(i) + ": empty name; names must be non-empty");
    if (!seen_names.insert(names_[i]).second) {
      Fail("node " + std::to_string(i) + " ('" + names_[i] + "'): duplicate name; names must be unique");
    }
    for (int d = 0; d < 3; ++d) {
      if (!std::isfinite(initial_positions_(d, i))) {
        Fail("node " + std::to_string(i) + " ('" + names_[i] + "'): coordinate " + "xyz"[d] +
             " = " + FormatNumber(initial_positions_(d, i)) + "; must be finite");
      }
    }
  }
  auto check_index = [&](const std::string& what, int idx) {
    if (idx < 0 || idx >= n) {
      Fail(what + ": node index " + std::to_string(idx) + " out of range; must be in [0, " +
           std::to_string(n - 1) + "]");
    }
  };
  std::vector<int> rods_at_node(n, 0);
  for (int r = 0; r < num_rods(); ++r) {
    const Rod& rod = rods_[r];
    const std::string what = "rod " + std::to_string(r);
    check_index(what, rod.node_a);
    check_index(what, rod.node_b);
    const std::string label = RodLabel(r);
    if (rod.node_a == rod.node_b) Fail(label + ": joins a node to itself; a rod needs two distinct nodes");
    std::string why;
    if (!FieldChecks()
             .Positive(label + ": length", rod.length, "m")
             .Positive(label + ": mass", rod.mass, "kg")
             .NonNegative(label + ": radius", rod.radius, "m")
             .Passed(&why)) {
      Fail(why);
    }
    const double start_length =
        (initial_positions_.col(rod.node_b) - initial_positions_.col(rod.node_a)).norm();
    if (!(start_length > 1e-12 * rod.length)) {
      Fail(label + ": its end nodes coincide in the start configuration; they must be apart");
    }
    ++rods_at_node[rod.node_a];
    ++rods_at_node[rod.node_b];
  }
  for (int i = 0; i < n; ++i) {
    if (rods_at_node[i] != 1) {
      Fail("node " + std::to_string(i) + " ('" + names_[i] + "'): on " +
           std::to_string(rods_at_node[i]) +
           " rods; each node must lie on exactly one rod (a tensegrity of isolated rods)");
    }
  }
  std::set<std::pair<int, int>> pairs;
  for (int c = 0; c < num_cables(); ++c) {
    const Cable& cable = cables_[c];
    const std::string what = "cable " + std::to_string(c);
    check_index(what, cable.node_a);
    check_index(what, cable.node_b);
    const std::string label = CableLabel(c);
    if (cable.node_a == cable.node_b) Fail(label + ": joins a node to itself; a cable needs two distinct nodes");
    std::string why;
    if (!FieldChecks()
             .Positive(label + ": rest_length", cable.rest_length, "m")
             .NonNegative(label + ": stiffness", cable.stiffness, "N/m")
             .Passed(&why)) {
      Fail(why);
    }
    const auto key = std::minmax(cable.node_a, cable.node_b);
    if (!pairs.insert(key).second) {
      Fail(label + ": a second cable between the same two nodes; at most one cable per node pair");
    }
  }
  const MassModel& m = mass_model_;
  if (!m.end_cap_masses.empty() && static_cast<int>(m.end_cap_masses.size()) != n) {
    Fail("mass model: " + std::to_string(m.end_cap_masses.size()) + " end-cap masses for " +
         std::to_string(n) + " nodes; must be one per node (or none)");
  }
  for (std::size_t i = 0; i < m.end_cap_masses.size(); ++i) {
    const double v = m.end_cap_masses[i];
    if (!(std::isfinite(v) && v >= 0)) {
      Fail("node " + std::to_string(i) + " ('" + names_[i] + "'): end_cap_mass = " + FormatNumber(v) +
           " kg; must be finite and >= 0");
    }
  }
  if (!m.actuator_masses.empty() && static_cast<int>(m.actuator_masses.size()) != num_cables()) {
    Fail("mass model: " + std::to_string(m.actuator_masses.size()) + " actuator masses for " +
         std::to_string(num_cables()) + " cables; must be one per cable (or none)");
  }
  for (std::size_t c = 0; c < m.actuator_masses.size(); ++c) {
    const double v = m.actuator_masses[c];
    if (!(std::isfinite(v) && v >= 0)) {
      Fail(CableLabel(static_cast<int>(c)) + ": actuator_mass = " + FormatNumber(v) +
           " kg; must be finite and >= 0");
    }
  }
  for (int d = 0; d < 3; ++d) {
    if (!std::isfinite(m.gravity[d])) {
      Fail(std::string("mass model: gravity ") + "xyz"[d] + " = " + FormatNumber(m.gravity[d]) +
           " m/s^2; must be finite");
    }
  }
  if (!(std::isfinite(m.ground_friction) && m.ground_friction >= 0)) {
    Fail("mass model: ground_friction = " + FormatNumber(m.ground_friction) + "; must be finite and >= 0");
  }
}

bool MassModel::has_point_masses() const {
  for (double v : end_cap_masses) {
    if (v != 0) return true;
  }
  for (double v : actuator_masses) {
    if (v != 0) return true;
  }
  return false;
}

bool MassModel::IsValid(int num_nodes, int num_cables, std::string* why) const {
  auto bad = [&](const std::string& message) {
    if (why) *why = message;
    return false;
  };
  if (!end_cap_masses.empty() && static_cast<int>(end_cap_masses.size()) != num_nodes) {
    return bad(std::to_string(end_cap_masses.size()) + " end-cap masses for " +
               std::to_string(num_nodes) + " nodes; must be one per node (or none)");
  }
  for (std::size_t i = 0; i < end_cap_masses.size(); ++i) {
    if (!(std::isfinite(end_cap_masses[i]) && end_cap_masses[i] >= 0)) {
      return bad("node " + std::to_string(i) + ": end_cap_mass = " + FormatNumber(end_cap_masses[i]) +
                 " kg; must be finite and >= 0");
    }
  }
  if (!actuator_masses.empty() && static_cast<int>(actuator_masses.size()) != num_cables) {
    return bad(std::to_string(actuator_masses.size()) + " actuator masses for " +
               std::to_string(num_cables) + " cables; must be one per cable (or none)");
  }
  for (std::size_t c = 0; c < actuator_masses.size(); ++c) {
    if (!(std::isfinite(actuator_masses[c]) && actuator_masses[c] >= 0)) {
      return bad("cable " + std::to_string(c) + ": actuator_mass = " + FormatNumber(actuator_masses[c]) +
                 " kg; must be finite and >= 0");
    }
  }
  for (int d = 0; d < 3; ++d) {
    if (!std::isfinite(gravity[d])) {
      return bad(std::string("gravity ") + "xyz"[d] + " = " + FormatNumber(gravity[d]) + " m/s^2; must be finite");
    }
  }
  if (!(std::isfinite(ground_friction) && ground_friction >= 0)) {
    return bad("ground_friction = " + FormatNumber(ground_friction) + "; must be finite and >= 0");
  }
  return true;
}

void Structure::DeriveClosedFaces() {
  const int n = num_nodes();
  std::map<std::pair<int, int>, int> cable_of_pair;
  std::vector<std::vector<int>> neighbours(n);
  for (int c = 0; c < num_cables(); ++c) {
    const auto [a, b] = std::minmax(cables_[c].node_a, cables_[c].node_b);
    cable_of_pair[{a, b}] = c;
    neighbours[a].push_back(b);
    neighbours[b].push_back(a);
  }
  for (auto& list : neighbours) std::sort(list.begin(), list.end());
  auto cable_between = [&](int a, int b) { return cable_of_pair.at(std::minmax(a, b)); };
  for (int a = 0; a < n; ++a) {
    for (int b : neighbours[a]) {
      if (b <= a) continue;
      for (int c : neighbours[b]) {
        if (c <= b) continue;
        if (!std::binary_search(neighbours[a].begin(), neighbours[a].end(), c)) continue;
        Face face;
        face.nodes = {a, b, c};
        face.cables = {cable_between(a, b), cable_between(b, c), cable_between(c, a)};
        closed_faces_.push_back(face);
      }
    }
  }
}

int Structure::OtherEnd(int node) const {
  const Rod& rod = rods_[rod_of_node_[node]];
  return rod.node_a == node ? rod.node_b : rod.node_a;
}

int Structure::NodeIndex(const std::string& name) const {
  for (int i = 0; i < num_nodes(); ++i) {
    if (names_[i] == name) return i;
  }
  Fail("unknown node '" + name + "'; the structure's nodes are named " + names_.front() + " ... " +
       names_.back());
}

int Structure::FindCable(int a, int b) const {
  for (int c = 0; c < num_cables(); ++c) {
    if ((cables_[c].node_a == a && cables_[c].node_b == b) ||
        (cables_[c].node_a == b && cables_[c].node_b == a)) {
      return c;
    }
  }
  return -1;
}

std::string Structure::CableLabel(int c) const {
  const Cable& cable = cables_[c];
  return "cable " + std::to_string(c) + " (" + names_[cable.node_a] + "-" + names_[cable.node_b] + ")";
}

std::string Structure::RodLabel(int r) const {
  const Rod& rod = rods_[r];
  return "rod " + std::to_string(r) + " (" + names_[rod.node_a] + "-" + names_[rod.node_b] + ")";
}

double Structure::total_mass() const {
  double m = 0;
  for (const Rod& rod : rods_) m += rod.mass;
  // Point masses only when present, so that a model without them keeps its bits.
  for (double v : mass_model_.end_cap_masses) {
    if (v != 0) m += v;
  }
  for (double v : mass_model_.actuator_masses) {
    if (v != 0) m += v;
  }
  return m;
}

Structure Structure::WithMassModel(MassModel mass_model) const {
  return Structure(names_, initial_positions_, rods_, cables_, std::move(mass_model));
}

Structure Structure::WithMasses(const std::vector<double>& rod_masses, MassModel mass_model) const {
  if (rod_masses.size() != rods_.size()) {
    throw std::invalid_argument("structure: " + std::to_string(rod_masses.size()) +
                                " rod masses for " + std::to_string(rods_.size()) +
                                " rods; must be one per rod");
  }
  std::vector<Rod> rods = rods_;
  for (std::size_t r = 0; r < rods.size(); ++r) rods[r].mass = rod_masses[r];
  return Structure(names_, initial_positions_, std::move(rods), cables_, std::move(mass_model));
}

Eigen::VectorXd NodeMasses(const Structure& structure) {
  Eigen::VectorXd masses = Eigen::VectorXd::Zero(structure.num_nodes());
  for (const Rod& rod : structure.rods()) {
    masses[rod.node_a] += 0.5 * rod.mass;
    masses[rod.node_b] += 0.5 * rod.mass;
  }
  const MassModel& m = structure.mass_model();
  for (std::size_t i = 0; i < m.end_cap_masses.size(); ++i) masses[static_cast<int>(i)] += m.end_cap_masses[i];
  for (std::size_t c = 0; c < m.actuator_masses.size(); ++c) {
    const Cable& cable = structure.cable(static_cast<int>(c));
    masses[cable.node_a] += 0.5 * m.actuator_masses[c];
    masses[cable.node_b] += 0.5 * m.actuator_masses[c];
  }
  return masses;
}

// ---- Built-in structures ------------------------------------------------------------------------

bool SixStrutOptions::IsValid(std::string* why) const {
  return FieldChecks()
      .Positive("rod_length", rod_length, "m")
      .Positive("rest_length", rest_length, "m")
      .NonNegative("stiffness", stiffness, "N/m")
      .Positive("rod_mass", rod_mass, "kg")
      .NonNegative("rod_radius", rod_radius, "m")
      .Passed(why);
}

Structure SixStrutBall(const SixStrutOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) Fail("six-strut ball: " + why);
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  // Rod r joins nodes 2r and 2r+1: the two points differing only in the sign of the φ coordinate.
  const double p[12][3] = {
      {0, 1, phi},  {0, 1, -phi},  {0, -1, phi},  {0, -1, -phi},  // rods 0, 1: along z
      {1, phi, 0},  {1, -phi, 0},  {-1, phi, 0},  {-1, -phi, 0},  // rods 2, 3: along y
      {phi, 0, 1},  {-phi, 0, 1},  {phi, 0, -1},  {-phi, 0, -1},  // rods 4, 5: along x
  };
  const double scale = options.rod_length / (2.0 * phi);
  Positions x(3, 12);
  for (int i = 0; i < 12; ++i) x.col(i) << p[i][0], p[i][1], p[i][2];
  x *= scale;
  std::vector<Rod> rods;
  for (int r = 0; r < 6; ++r) {
    rods.push_back({.node_a = 2 * r, .node_b = 2 * r + 1, .length = options.rod_length,
                    .mass = options.rod_mass, .radius = options.rod_radius});
  }
  // Cables: icosahedron edges (unscaled length 2) except those between two parallel rods
  // (rods 2k and 2k+1 are parallel).
  std::vector<Cable> cables;
  const double edge = 2.0 * scale;
  for (int a = 0; a < 12; ++a) {
    for (int b = a + 1; b < 12; ++b) {
      if (std::abs((x.col(b) - x.col(a)).norm() - edge) > 1e-9 * edge) continue;
      if (a / 4 == b / 4) continue;  // both on the same parallel pair of rods
      cables.push_back({.node_a = a, .node_b = b, .rest_length = options.rest_length,
                        .stiffness = options.stiffness});
    }
  }
  return Structure({}, std::move(x), std::move(rods), std::move(cables));
}

bool PrismOptions::IsValid(std::string* why) const {
  return FieldChecks()
      .AtLeast("num_struts", num_struts, 3)
      .Positive("radius", radius, "m")
      .Positive("height", height, "m")
      .Check(std::isfinite(rest_length_ratio) && rest_length_ratio > 0 && rest_length_ratio <= 1,
             "rest_length_ratio", rest_length_ratio, "", "in (0, 1]")
      .NonNegative("stiffness", stiffness, "N/m")
      .Positive("rod_mass", rod_mass, "kg")
      .NonNegative("rod_radius", rod_radius, "m")
      .Passed(why);
}

Structure RegularPrism(const PrismOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) Fail("prism: " + why);
  const int n = options.num_struts;
  Positions x(3, 2 * n);
  std::vector<std::string> names(2 * n);
  for (int i = 0; i < n; ++i) {
    const double angle = 2.0 * M_PI * i / n;
    x.col(i) << options.radius * std::cos(angle), options.radius * std::sin(angle), 0.0;
    x.col(n + i) << options.radius * std::cos(angle), options.radius * std::sin(angle), options.height;
    names[i] = "b" + std::to_string(i);
    names[n + i] = "t" + std::to_string(i);
  }
  auto length = [&](int a, int b) { return (x.col(b) - x.col(a)).norm(); };
  std::vector<Rod> rods;
  for (int i = 0; i < n; ++i) {
    const int a = i, b = n + (i + 1) % n;
    rods.push_back({.node_a = a, .node_b = b, .length = length(a, b), .mass = options.rod_mass,
                    .radius = options.rod_radius});
  }
  std::vector<Cable> cables;
  auto add_cable = [&](int a, int b) {
    cables.push_back({.node_a = a, .node_b = b,
                      .rest_length = options.rest_length_ratio * length(a, b),
                      .stiffness = options.stiffness});
  };
  for (int i = 0; i < n; ++i) add_cable(i, (i + 1) % n);          // bottom polygon
  for (int i = 0; i < n; ++i) add_cable(n + i, n + (i + 1) % n);  // top polygon
  for (int i = 0; i < n; ++i) add_cable(i, n + i);                // verticals
  return Structure(std::move(names), std::move(x), std::move(rods), std::move(cables));
}

}  // namespace tensegrity
