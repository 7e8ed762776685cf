#include "formfind/ntrt_yaml.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "formfind/atomic_file.h"
#include "formfind/internal/format.h"

namespace tensegrity {
namespace {

using internal::FieldChecks;
using internal::FormatNumber;

// What a YAML node holds, for messages: its text if scalar, else its kind.
std::string Describe(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Scalar:
      return "'" + node.Scalar() + "'";
    case YAML::NodeType::Sequence:
      return "a list of " + std::to_string(node.size()) + " items";
    case YAML::NodeType::Map:
      return "a map";
    case YAML::NodeType::Null:
      return "nothing";
    default:
      return "an undefined value";
  }
}

std::string Join(const std::vector<std::string>& items, const std::string& separator) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i) out += separator;
    out += items[i];
  }
  return out;
}

// A set of tags from an NTRT key: "rod superball" carries the tags "rod" and "superball".
std::set<std::string> SplitTags(const std::string& key) {
  std::set<std::string> tags;
  std::istringstream in(key);
  for (std::string tag; in >> tag;) tags.insert(tag);
  return tags;
}

// Whether `text` is well-formed UTF-8 (RFC 3629: no overlong forms, no surrogates, nothing above
// U+10FFFF), the rule JSON model files and nlohmann::json's writer apply to node names.
bool IsValidUtf8(const std::string& text) {
  const auto* s = reinterpret_cast<const unsigned char*>(text.data());
  const std::size_t n = text.size();
  for (std::size_t i = 0; i < n;) {
    const unsigned char c = s[i];
    int length = 0;
    unsigned char low = 0x80, high = 0xBF;  // the allowed range of the second byte
    if (c < 0x80) {
      ++i;
      continue;
    } else if (c >= 0xC2 && c <= 0xDF) {
      length = 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
      length = 3;
      if (c == 0xE0) low = 0xA0;
      if (c == 0xED) high = 0x9F;
    } else if (c >= 0xF0 && c <= 0xF4) {
      length = 4;
      if (c == 0xF0) low = 0x90;
      if (c == 0xF4) high = 0x8F;
    } else {
      return false;
    }
    if (n - i < static_cast<std::size_t>(length)) return false;
    if (s[i + 1] < low || s[i + 1] > high) return false;
    for (int k = 2; k < length; ++k) {
      if (s[i + k] < 0x80 || s[i + k] > 0xBF) return false;
    }
    i += length;
  }
  return true;
}

enum class BuilderKind { kRod, kCable };

struct Builder {
  std::string key;              // as written in the file
  std::set<std::string> tags;   // the tags it matches
  std::string builder_class;
  BuilderKind kind = BuilderKind::kRod;
  std::map<std::string, double> parameters;  // numeric parameters with NTRT defaults filled in
  YAML::Mark mark;
};

struct Pair {
  int node_a = -1, node_b = -1;
  const Builder* builder = nullptr;
  std::string group;  // the pair group's key
  int line = 0;       // 1-based, 0 if unknown
};

// NTRT's parameter names and defaults per builder class (src/yamlbuilder/TensegrityModel.h).
const std::map<std::string, double>& RodDefaults() {
  static const std::map<std::string, double> defaults = {
      {"radius", 0.5}, {"density", 1.0}, {"friction", 1.0}, {"roll_friction", 0.0},
      {"restitution", 0.2}};
  return defaults;
}
const std::map<std::string, double>& BasicActuatorDefaults() {
  static const std::map<std::string, double> defaults = {
      {"stiffness", 1000.0},      {"damping", 10.0},          {"pretension", 0.0},
      {"history", 0.0},           {"max_tension", 1000.0},    {"target_velocity", 100.0},
      {"min_actual_length", 0.1}, {"min_rest_length", 0.1},   {"rotation", 0.0}};
  return defaults;
}
const std::map<std::string, double>& KinematicActuatorDefaults() {
  static const std::map<std::string, double> defaults = {
      {"stiffness", 1000.0},     {"damping", 10.0},          {"pretension", 0.0},
      {"radius", 1.0},           {"motor_friction", 0.0},    {"motor_inertia", 1.0},
      {"back_drivable", 0.0},    {"history", 0.0},           {"max_tension", 1000.0},
      {"target_velocity", 100.0}, {"min_actual_length", 0.1}, {"min_rest_length", 0.1},
      {"rotation", 0.0}};
  return defaults;
}
// Boolean parameters of the basic actuator classes.
const std::set<std::string>& BasicActuatorFlags() {
  static const std::set<std::string> flags = {"moveCablePointAToEdge", "moveCablePointBToEdge"};
  return flags;
}
// Parameters that are physical magnitudes and must not be negative.
bool MustBeNonNegative(const std::string& name) {
  static const std::set<std::string> names = {"radius",      "density",         "stiffness",
                                              "damping",     "pretension",      "max_tension",
                                              "target_velocity", "min_actual_length",
                                              "min_rest_length", "motor_inertia"};
  return names.count(name) > 0;
}
std::string UnitOf(const std::string& name) {
  if (name == "radius" || name == "min_actual_length" || name == "min_rest_length") return " (file length units)";
  if (name == "density") return " (kg per cubic file length unit)";
  if (name == "stiffness") return " (N/m)";
  if (name == "pretension" || name == "max_tension") return " (file force units)";
  return "";
}

class NtrtParser {
 public:
  NtrtParser(std::string source, const NtrtLoadOptions& options)
      : source_(std::move(source)), options_(options) {}

  Structure Parse(const std::string& text);

 private:
  [[noreturn]] void Fail(const std::string& message) const {
    throw std::invalid_argument("NTRT file '" + source_ + "': " + message);
  }
  [[noreturn]] void Fail(const YAML::Mark& mark, const std::string& message) const {
    if (mark.is_null()) Fail(message);
    throw std::invalid_argument("NTRT file '" + source_ + "', line " + std::to_string(mark.line + 1) +
                                ": " + message);
  }
  [[noreturn]] void Fail(const YAML::Node& node, const std::string& message) const {
    Fail(node.Mark(), message);
  }

  std::string KeyText(const YAML::Node& key, const std::string& what) const {
    if (!key.IsScalar() || key.Scalar().empty()) {
      Fail(key, what + " key " + Describe(key) + "; must be a non-empty name");
    }
    return key.Scalar();
  }

  void ParseNodes(const YAML::Node& nodes);
  void ParseBuilders(const YAML::Node& builders);
  void ParsePairGroups(const YAML::Node& pair_groups);
  void CheckIsolatedRods() const;
  Structure Build() const;

  std::string NodeListHint() const {
    std::vector<std::string> shown;
    for (std::size_t i = 0; i < names_.size() && i < 30; ++i) shown.push_back(names_[i]);
    std::string hint = "the file's nodes are " + Join(shown, ", ");
    if (names_.size() > shown.size()) hint += ", ... (" + std::to_string(names_.size()) + " nodes)";
    return hint;
  }

  std::string source_;
  NtrtLoadOptions options_;
  std::vector<std::string> names_;
  std::map<std::string, int> node_index_;
  std::vector<Eigen::Vector3d> coordinates_;  // as in the file
  std::vector<Builder> builders_;
  std::vector<Pair> rods_;
  std::vector<Pair> cables_;
};

Structure NtrtParser::Parse(const std::string& text) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    if (e.mark.is_null()) Fail("YAML syntax error: " + e.msg);
    Fail("YAML syntax error at line " + std::to_string(e.mark.line + 1) + ", column " +
         std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
  if (root.IsNull()) Fail("the file is empty; expected the keys nodes, pair_groups and builders");
  if (!root.IsMap()) {
    Fail(root, "the top level is " + Describe(root) +
                   "; must be a map with the keys nodes, pair_groups and builders");
  }
  std::set<std::string> seen;
  YAML::Node nodes, pair_groups, builders;
  for (const auto& entry : root) {
    const std::string key = KeyText(entry.first, "top-level");
    if (!seen.insert(key).second) Fail(entry.first, "top-level key '" + key + "' appears twice; keys must be unique");
    if (key == "nodes") {
      nodes = entry.second;
    } else if (key == "pair_groups") {
      pair_groups = entry.second;
    } else if (key == "builders") {
      builders = entry.second;
    } else if (key == "substructures" || key == "bond_groups") {
      Fail(entry.first, "'" + key +
                            "' (composition of several NTRT files) is not supported by this loader; "
                            "flatten the structure into one file with only nodes, pair_groups and "
                            "builders");
    } else {
      Fail(entry.first, "unknown top-level key '" + key +
                            "'; the accepted keys are nodes, pair_groups and builders");
    }
  }
  for (const char* required : {"nodes", "pair_groups", "builders"}) {
    if (!seen.count(required)) Fail(std::string("no '") + required + "' key; an NTRT structure needs nodes, pair_groups and builders");
  }
  ParseNodes(nodes);
  ParseBuilders(builders);
  ParsePairGroups(pair_groups);
  CheckIsolatedRods();
  return Build();
}

void NtrtParser::ParseNodes(const YAML::Node& nodes) {
  if (!nodes.IsMap() || nodes.size() == 0) {
    Fail(nodes, "'nodes' is " + Describe(nodes) + "; must be a map of node name -> [x, y, z]");
  }
  for (const auto& entry : nodes) {
    const std::string name = KeyText(entry.first, "node");
    if (!IsValidUtf8(name)) {
      Fail(entry.first, "node name '" + name + "' is not valid UTF-8; node names must be UTF-8 text "
                        "(they are written to JSON model files)");
    }
    if (node_index_.count(name)) Fail(entry.first, "node '" + name + "' is defined twice; node names must be unique");
    const YAML::Node& xyz = entry.second;
    if (!xyz.IsSequence() || xyz.size() != 3) {
      Fail(xyz, "node '" + name + "': " + Describe(xyz) + "; must be three coordinates [x, y, z]");
    }
    Eigen::Vector3d p;
    for (int d = 0; d < 3; ++d) {
      const YAML::Node& value = xyz[d];
      double v = 0;
      if (!value.IsScalar() || !YAML::convert<double>::decode(value, v)) {
        Fail(value, "node '" + name + "': coordinate " + "xyz"[d] + " = " + Describe(value) +
                        " is not a number; coordinates must be finite numbers");
      }
      if (!std::isfinite(v)) {
        Fail(value, "node '" + name + "': coordinate " + "xyz"[d] + " = " + value.Scalar() +
                        "; coordinates must be finite numbers");
      }
      p[d] = v;
    }
    node_index_[name] = static_cast<int>(names_.size());
    names_.push_back(name);
    coordinates_.push_back(p);
  }
}

void NtrtParser::ParseBuilders(const YAML::Node& builders) {
  if (!builders.IsMap() || builders.size() == 0) {
    Fail(builders, "'builders' is " + Describe(builders) +
                       "; must be a map of tag -> {class, parameters}");
  }
  std::set<std::string> keys;
  for (const auto& entry : builders) {
    Builder builder;
    builder.key = KeyText(entry.first, "builder");
    builder.tags = SplitTags(builder.key);
    builder.mark = entry.first.Mark();
    const std::string label = "builder '" + builder.key + "'";
    if (!keys.insert(builder.key).second) Fail(entry.first, label + " is defined twice; builder tags must be unique");
    if (builder.tags.empty()) Fail(entry.first, label + ": no tag; a builder needs at least one tag");
    const YAML::Node& body = entry.second;
    if (!body.IsMap()) Fail(body, label + ": " + Describe(body) + "; must be a map {class, parameters}");
    YAML::Node class_node, parameters;
    std::set<std::string> fields;
    for (const auto& field : body) {
      const std::string name = KeyText(field.first, label);
      if (!fields.insert(name).second) Fail(field.first, label + ": key '" + name + "' appears twice; keys must be unique");
      if (name == "class") {
        class_node = field.second;
      } else if (name == "parameters") {
        parameters = field.second;
      } else {
        Fail(field.first, label + ": unknown key '" + name + "'; a builder has only 'class' and 'parameters'");
      }
    }
    if (!class_node || !class_node.IsScalar()) {
      Fail(body, label + ": no 'class'; a builder needs a class such as tgRodInfo or tgBasicActuatorInfo");
    }
    builder.builder_class = class_node.Scalar();
    const std::map<std::string, double>* defaults = nullptr;
    bool has_flags = false;
    if (builder.builder_class == "tgRodInfo") {
      builder.kind = BuilderKind::kRod;
      defaults = &RodDefaults();
    } else if (builder.builder_class == "tgBasicActuatorInfo" ||
               builder.builder_class == "tgBasicContactCableInfo") {
      builder.kind = BuilderKind::kCable;
      defaults = &BasicActuatorDefaults();
      has_flags = true;
    } else if (builder.builder_class == "tgKinematicActuatorInfo" ||
               builder.builder_class == "tgKinematicContactCableInfo") {
      builder.kind = BuilderKind::kCable;
      defaults = &KinematicActuatorDefaults();
    } else {
      Fail(class_node, label + ": class '" + builder.builder_class +
                           "' is not supported; rods need tgRodInfo and cables tgBasicActuatorInfo, "
                           "tgBasicContactCableInfo, tgKinematicActuatorInfo or "
                           "tgKinematicContactCableInfo (this toolkit models isolated rods and "
                           "cables only)");
    }
    builder.parameters = *defaults;
    if (parameters && !parameters.IsNull()) {
      if (!parameters.IsMap()) {
        Fail(parameters, label + ": parameters are " + Describe(parameters) + "; must be a map of name -> value");
      }
      std::set<std::string> given;
      for (const auto& p : parameters) {
        const std::string name = KeyText(p.first, label + " parameter");
        if (!given.insert(name).second) Fail(p.first, label + ": parameter '" + name + "' is given twice");
        if (has_flags && BasicActuatorFlags().count(name)) {
          bool flag = false;
          if (!p.second.IsScalar() || !YAML::convert<bool>::decode(p.second, flag)) {
            Fail(p.second, label + ": parameter " + name + " = " + Describe(p.second) + "; must be true or false");
          }
          continue;
        }
        if (!defaults->count(name)) {
          std::vector<std::string> accepted;
          for (const auto& [known, value] : *defaults) accepted.push_back(known);
          if (has_flags) accepted.insert(accepted.end(), BasicActuatorFlags().begin(), BasicActuatorFlags().end());
          Fail(p.first, label + ": parameter '" + name + "' is not a " + builder.builder_class +
                            " parameter; the accepted ones are " + Join(accepted, ", "));
        }
        double v = 0;
        if (!p.second.IsScalar() || !YAML::convert<double>::decode(p.second, v) || !std::isfinite(v)) {
          Fail(p.second, label + ": parameter " + name + " = " + Describe(p.second) + "; must be a finite number");
        }
        if (MustBeNonNegative(name) && v < 0) {
          Fail(p.second, label + ": " + name + " = " + FormatNumber(v) + UnitOf(name) + "; must be >= 0");
        }
        builder.parameters[name] = v;
      }
    }
    builders_.push_back(std::move(builder));
  }
}

void NtrtParser::ParsePairGroups(const YAML::Node& pair_groups) {
  if (!pair_groups.IsMap() || pair_groups.size() == 0) {
    Fail(pair_groups, "'pair_groups' is " + Describe(pair_groups) +
                          "; must be a map of tag -> list of [node, node]");
  }
  std::set<std::string> groups;
  std::map<std::pair<int, int>, Pair> seen_pairs;
  for (const auto& entry : pair_groups) {
    const std::string key = KeyText(entry.first, "pair group");
    const std::string label = "pair group '" + key + "'";
    if (!groups.insert(key).second) Fail(entry.first, label + " is defined twice; pair group tags must be unique");
    const std::set<std::string> tags = SplitTags(key);
    std::vector<const Builder*> matches;
    for (const Builder& b : builders_) {
      if (std::includes(tags.begin(), tags.end(), b.tags.begin(), b.tags.end())) matches.push_back(&b);
    }
    if (matches.empty()) {
      std::vector<std::string> names;
      for (const Builder& b : builders_) names.push_back("'" + b.key + "'");
      std::string message = label + ": its tags match no builder (the builders are " + Join(names, ", ") +
                            "); every pair group needs a builder whose tags it carries, which "
                            "decides whether its pairs are rods or cables";
      if (tags.count("rod") || tags.count("string")) {
        message += " (NTRT would fall back to a default builder for the tag 'rod' or 'string'; "
                   "this loader needs the parameters stated)";
      }
      Fail(entry.first, message);
    }
    if (matches.size() > 1) {
      std::vector<std::string> names;
      for (const Builder* b : matches) names.push_back("'" + b->key + "'");
      Fail(entry.first, label + ": its tags match several builders (" + Join(names, ", ") +
                            "); a pair group must match exactly one builder");
    }
    const Builder* builder = matches.front();
    const YAML::Node& pairs = entry.second;
    if (pairs.IsNull()) continue;  // an empty group, as NTRT allows
    if (!pairs.IsSequence()) Fail(pairs, label + ": " + Describe(pairs) + "; must be a list of [node, node] pairs");
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      const YAML::Node& pair = pairs[i];
      const std::string what = label + ", pair " + std::to_string(i);
      if (!pair.IsSequence() || pair.size() != 2) {
        Fail(pair, what + ": " + Describe(pair) + "; must be two node names [node, node]");
      }
      int ends[2];
      for (int e = 0; e < 2; ++e) {
        const YAML::Node& end = pair[e];
        if (!end.IsScalar()) Fail(end, what + ": end " + Describe(end) + "; must be a node name");
        const auto it = node_index_.find(end.Scalar());
        if (it == node_index_.end()) {
          Fail(end, what + ": unknown node '" + end.Scalar() + "'; pairs must join nodes defined under 'nodes' (" +
                        NodeListHint() + ")");
        }
        ends[e] = it->second;
      }
      const std::string pair_text = "[" + names_[ends[0]] + ", " + names_[ends[1]] + "]";
      if (ends[0] == ends[1]) {
        Fail(pair, what + " " + pair_text + ": joins a node to itself; a pair needs two distinct nodes");
      }
      Pair p{.node_a = ends[0], .node_b = ends[1], .builder = builder, .group = key,
             .line = pair.Mark().is_null() ? 0 : pair.Mark().line + 1};
      const auto unordered = std::minmax(ends[0], ends[1]);
      const auto [it, inserted] = seen_pairs.emplace(unordered, p);
      if (!inserted) {
        const Pair& first = it->second;
        Fail(pair, what + " " + pair_text + ": the same two nodes are already joined by a pair in "
                       "pair group '" + first.group + "'" +
                       (first.line ? " (line " + std::to_string(first.line) + ")" : std::string()) +
                       "; each pair of nodes may be joined once");
      }
      (builder->kind == BuilderKind::kRod ? rods_ : cables_).push_back(p);
    }
  }
  if (rods_.empty()) Fail("no rods: no pair group uses a tgRodInfo builder; a tensegrity needs rods");
}

void NtrtParser::CheckIsolatedRods() const {
  const int n = static_cast<int>(names_.size());
  std::vector<std::vector<int>> rods_at(n);
  for (int r = 0; r < static_cast<int>(rods_.size()); ++r) {
    rods_at[rods_[r].node_a].push_back(r);
    rods_at[rods_[r].node_b].push_back(r);
  }
  for (int i = 0; i < n; ++i) {
    if (rods_at[i].size() == 1) continue;
    if (rods_at[i].empty()) {
      Fail("node '" + names_[i] + "' lies on no rod; this is not a tensegrity of isolated rods: "
           "every node must lie on exactly one rod");
    }
    std::vector<std::string> list;
    for (int r : rods_at[i]) list.push_back(names_[rods_[r].node_a] + "-" + names_[rods_[r].node_b]);
    Fail("node '" + names_[i] + "' lies on " + std::to_string(rods_at[i].size()) + " rods (" +
         Join(list, ", ") + "); this is not a tensegrity of isolated rods: every node must lie on "
         "exactly one rod" + (cables_.empty() ? " (and the file has no cables)" : ""));
  }
}

Structure NtrtParser::Build() const {
  const double s = options_.length_scale;
  const int n = static_cast<int>(names_.size());
  Positions x(3, n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d& p = coordinates_[i];
    if (options_.y_up_to_z_up) {
      x.col(i) << s * p.x(), -s * p.z(), s * p.y();
    } else {
      x.col(i) = s * p;
    }
  }
  auto file_length = [&](const Pair& p) { return (coordinates_[p.node_b] - coordinates_[p.node_a]).norm(); };
  auto pair_label = [&](const char* kind, int index, const Pair& p) {
    return std::string(kind) + " " + std::to_string(index) + " (" + names_[p.node_a] + "-" +
           names_[p.node_b] + ", pair group '" + p.group + "'" +
           (p.line ? ", line " + std::to_string(p.line) : std::string()) + ")";
  };

  std::vector<Rod> rods;
  for (int r = 0; r < static_cast<int>(rods_.size()); ++r) {
    const Pair& p = rods_[r];
    const auto& parameters = p.builder->parameters;
    const double radius_file = parameters.at("radius");
    const double density = parameters.at("density");
    const double length_file = file_length(p);
    Rod rod{.node_a = p.node_a, .node_b = p.node_b, .length = s * length_file};
    if (options_.rod_mass) {
      rod.mass = *options_.rod_mass;
    } else {
      rod.mass = density * M_PI * radius_file * radius_file * length_file;
      if (!(rod.mass > 0)) {
        Fail(pair_label("rod", r, p) + ": mass = density × π radius² × length = " + FormatNumber(density) +
             " × π × " + FormatNumber(radius_file) + "² × " + FormatNumber(length_file) + " = " + FormatNumber(rod.mass) +
             " kg (builder '" + p.builder->key + "'); must be > 0: give a positive density and "
             "radius, or set a rod mass override");
      }
    }
    rod.radius = options_.rod_radius ? *options_.rod_radius : s * radius_file;
    rods.push_back(rod);
  }

  std::vector<Cable> cables;
  for (int c = 0; c < static_cast<int>(cables_.size()); ++c) {
    const Pair& p = cables_[c];
    const auto& parameters = p.builder->parameters;
    const double stiffness = options_.stiffness ? *options_.stiffness : parameters.at("stiffness");
    const double pretension = options_.pretension ? *options_.pretension : s * parameters.at("pretension");
    const double start_length = s * file_length(p);
    double rest_length = 0;
    if (options_.rest_length) {
      rest_length = *options_.rest_length;
    } else if (stiffness == 0) {
      if (pretension != 0) {
        Fail(pair_label("cable", c, p) + ": pretension = " + FormatNumber(pretension) +
             " N with stiffness 0 N/m; a cable of zero stiffness cannot hold a pretension "
             "(rest length = start length − pretension / stiffness)");
      }
      rest_length = start_length;
    } else {
      rest_length = start_length - pretension / stiffness;
    }
    if (!(rest_length > 0)) {
      Fail(pair_label("cable", c, p) + ": rest length = start length − pretension / stiffness = " +
           FormatNumber(start_length) + " m − " + FormatNumber(pretension) + " N / " + FormatNumber(stiffness) + " N/m = " +
           FormatNumber(rest_length) + " m (builder '" + p.builder->key + "'" +
           (s != 1 ? ", length_scale " + FormatNumber(s) : std::string()) +
           "); must be > 0 (NTRT's tgBasicActuator rule): lower the pretension or raise the stiffness");
    }
    cables.push_back({.node_a = p.node_a, .node_b = p.node_b, .rest_length = rest_length,
                      .stiffness = stiffness});
  }

  MassModel mass_model;
  if (options_.end_cap_mass) mass_model.end_cap_masses.assign(names_.size(), *options_.end_cap_mass);
  if (options_.actuator_mass) mass_model.actuator_masses.assign(cables.size(), *options_.actuator_mass);
  try {
    return Structure(names_, std::move(x), std::move(rods), std::move(cables), std::move(mass_model));
  } catch (const std::invalid_argument& e) {
    Fail(e.what());
  }
}

// An optional override: unset, or finite and > 0 (>= 0 when allow_zero).
void CheckOption(FieldChecks* checks, const char* name, const std::optional<double>& value, bool allow_zero,
                 const char* unit) {
  if (!value) return;
  if (allow_zero) {
    checks->NonNegative(name, *value, unit);
  } else {
    checks->Positive(name, *value, unit);
  }
}

}  // namespace

bool NtrtLoadOptions::IsValid(std::string* why) const {
  FieldChecks checks;
  checks.Positive("length_scale", length_scale, "m per file unit");
  CheckOption(&checks, "stiffness", stiffness, true, "N/m");
  CheckOption(&checks, "pretension", pretension, true, "N");
  CheckOption(&checks, "rest_length", rest_length, false, "m");
  CheckOption(&checks, "rod_mass", rod_mass, false, "kg");
  CheckOption(&checks, "rod_radius", rod_radius, true, "m");
  CheckOption(&checks, "end_cap_mass", end_cap_mass, true, "kg");
  CheckOption(&checks, "actuator_mass", actuator_mass, true, "kg");
  return checks.Passed(why);
}

Structure LoadNtrtYamlString(const std::string& text, const NtrtLoadOptions& options,
                             const std::string& source_name) {
  std::string why;
  if (!options.IsValid(&why)) {
    throw std::invalid_argument("NTRT file '" + source_name + "': load options: " + why);
  }
  NtrtParser parser(source_name, options);
  try {
    return parser.Parse(text);
  } catch (const YAML::Exception& e) {
    // Anything yaml-cpp throws past the checks above (it should not): keep the position.
    throw std::invalid_argument("NTRT file '" + source_name + "': " + e.what());
  }
}

Structure LoadNtrtYaml(const std::string& path, const NtrtLoadOptions& options) {
  return LoadNtrtYamlString(ReadFile(path), options, path);
}

}  // namespace tensegrity
