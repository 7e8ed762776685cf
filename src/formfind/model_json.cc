#include "formfind/model_json.h"

#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "formfind/atomic_file.h"
#include "formfind/internal/format.h"
#include "formfind/json.h"

namespace tensegrity {
namespace {

using Json = nlohmann::json;

constexpr const char* kFormat = "tensegrity-model";
constexpr int kVersion = 1;

using internal::FormatNumber;

// Appends j's compact text (as j.dump() writes it) to `out`, stopping once `out` is longer than
// `limit`. Unlike j.dump() it neither copies all of a huge value nor recurses once per nesting
// level of the whole value (a stack overflow on deeply nested input, found by fuzzing): each
// level adds a bracket first, so the recursion is at most `limit` + 1 deep.
void AppendShortText(const Json& j, std::size_t limit, std::string* out) {
  if (!j.is_structured()) {
    *out += j.dump();
    return;
  }
  *out += j.is_array() ? '[' : '{';
  bool first = true;
  for (auto it = j.begin(); it != j.end() && out->size() <= limit; ++it) {
    if (!first) *out += ',';
    first = false;
    if (j.is_object()) *out += Json(it.key()).dump() + ':';
    AppendShortText(it.value(), limit, out);
  }
  if (out->size() <= limit) *out += j.is_array() ? ']' : '}';
}

// A JSON value for messages: its text (shortened) and its type.
std::string Describe(const Json& j) {
  std::string text;
  AppendShortText(j, 40, &text);
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return text + " (" + j.type_name() + ")";
}

// Parses JSON, refusing duplicate keys (nlohmann would silently keep the last one).
// `prefix` starts every message ("model file 'x.json'").
Json ParseJson(const std::string& text, const std::string& prefix) {
  std::vector<std::set<std::string>> keys_in_open_objects;
  auto callback = [&](int /*depth*/, Json::parse_event_t event, Json& parsed) {
    switch (event) {
      case Json::parse_event_t::object_start:
        keys_in_open_objects.emplace_back();
        break;
      case Json::parse_event_t::object_end:
        keys_in_open_objects.pop_back();
        break;
      case Json::parse_event_t::key: {
        const std::string key = parsed.get<std::string>();
        if (!keys_in_open_objects.back().insert(key).second) {
          throw std::invalid_argument(prefix + ": key '" + key +
                                      "' appears twice in one object; keys must be unique");
        }
        break;
      }
      default:
        break;
    }
    return true;
  };
  try {
    return Json::parse(text, callback);
  } catch (const Json::exception& e) {  // parse_error; out_of_range for a number like 1e999
    std::string what = e.what();
    if (const std::size_t end = what.find("] "); what.rfind("[json.exception", 0) == 0 && end != std::string::npos) {
      what = what.substr(end + 2);
    }
    throw std::invalid_argument(prefix + ": invalid JSON: " + what);
  }
}

class ModelReader {
 public:
  explicit ModelReader(std::string source) : prefix_("model file '" + std::move(source) + "'") {}

  Structure Read(const std::string& text);

 private:
  [[noreturn]] void Fail(const std::string& message) const {
    throw std::invalid_argument(prefix_ + ": " + message);
  }
  [[noreturn]] void FailAt(const std::string& key, std::size_t index, const std::string& message) const {
    Fail("key '" + key + "', index " + std::to_string(index) + ": " + message);
  }

  const Json& Array(const std::string& key, const std::string& rule) const {
    const Json& j = root_->at(key);
    if (!j.is_array()) Fail("key '" + key + "': " + Describe(j) + "; must be " + rule);
    return j;
  }
  // A list of `expected` finite numbers; `unit` and `rule` for messages.
  std::vector<double> Numbers(const std::string& key, std::size_t expected, const std::string& per,
                              const std::string& unit) const {
    const Json& j = Array(key, "a list of numbers, one per " + per);
    if (j.size() != expected) {
      Fail("key '" + key + "': " + std::to_string(j.size()) + " values for " + std::to_string(expected) +
           " " + per + "s; must be one per " + per);
    }
    std::vector<double> values;
    for (std::size_t i = 0; i < j.size(); ++i) {
      if (!j[i].is_number()) FailAt(key, i, Describe(j[i]) + "; must be a number (" + unit + ")");
      const double v = j[i].get<double>();
      if (!std::isfinite(v)) FailAt(key, i, FormatNumber(v) + " " + unit + "; must be finite");
      values.push_back(v);
    }
    return values;
  }
  int NodeRef(const std::string& key, std::size_t index, const Json& ref) const;
  std::vector<std::pair<int, int>> Pairs(const std::string& key) const;

  std::string prefix_;
  const Json* root_ = nullptr;
  std::vector<std::string> names_;
  std::map<std::string, int> index_of_name_;
  int num_nodes_ = 0;
};

int ModelReader::NodeRef(const std::string& key, std::size_t index, const Json& ref) const {
  if (ref.is_number_integer()) {
    const auto i = ref.get<long long>();
    if (i < 0 || i >= num_nodes_) {
      FailAt(key, index, "node index " + std::to_string(i) + " out of range; must be in [0, " +
                             std::to_string(num_nodes_ - 1) + "] or a node name");
    }
    return static_cast<int>(i);
  }
  if (ref.is_string()) {
    const auto it = index_of_name_.find(ref.get<std::string>());
    if (it == index_of_name_.end()) {
      FailAt(key, index, "unknown node '" + ref.get<std::string>() +
                             "'; node names must be those of 'node_names' (default n0, n1, ...)");
    }
    return it->second;
  }
  FailAt(key, index, "end " + Describe(ref) + "; must be an integer node index or a node name");
}

std::vector<std::pair<int, int>> ModelReader::Pairs(const std::string& key) const {
  const Json& j = Array(key, "a list of [a, b] node pairs");
  std::vector<std::pair<int, int>> pairs;
  for (std::size_t i = 0; i < j.size(); ++i) {
    if (!j[i].is_array() || j[i].size() != 2) {
      FailAt(key, i, Describe(j[i]) + "; must be a pair [a, b] of node indices or names");
    }
    pairs.emplace_back(NodeRef(key, i, j[i][0]), NodeRef(key, i, j[i][1]));
  }
  return pairs;
}

Structure ModelReader::Read(const std::string& text) {
  const Json root = ParseJson(text, prefix_);
  root_ = &root;
  if (!root.is_object()) Fail("the top level is " + Describe(root) + "; must be an object");

  static const std::set<std::string> required = {"format", "version", "nodes", "rods",
                                                 "cables", "rest_lengths", "stiffness"};
  static const std::set<std::string> optional = {"node_names",     "rod_lengths",     "rod_masses",
                                                 "rod_radii",      "name",            "closed_faces",
                                                 "end_cap_masses", "actuator_masses", "gravity",
                                                 "ground_friction"};
  auto accepted = [&] {
    std::string list;
    for (const char* k : {"format", "version", "node_names", "nodes", "rods", "rod_lengths", "rod_masses",
                          "rod_radii", "cables", "rest_lengths", "stiffness", "end_cap_masses",
                          "actuator_masses", "gravity", "ground_friction", "name", "closed_faces"}) {
      list += (list.empty() ? "" : ", ") + std::string(k);
    }
    return list;
  };
  for (const auto& [key, value] : root.items()) {
    if (!required.count(key) && !optional.count(key)) {
      Fail("unknown key '" + key + "'; the accepted keys are " + accepted());
    }
  }
  for (const char* key : {"format", "version", "nodes", "rods", "cables", "rest_lengths", "stiffness"}) {
    if (!root.contains(key)) Fail(std::string("no key '") + key + "'; a model needs " + "format, version, nodes, rods, cables, rest_lengths and stiffness");
  }
  const Json& format = root.at("format");
  if (!format.is_string() || format.get<std::string>() != kFormat) {
    Fail("key 'format': " + Describe(format) + "; must be \"" + kFormat + "\"");
  }
  const Json& version = root.at("version");
  if (!version.is_number_integer() || version.get<long long>() != kVersion) {
    Fail("key 'version': " + Describe(version) + "; must be " + std::to_string(kVersion) +
         " (this toolkit reads version " + std::to_string(kVersion) + ")");
  }

  // Nodes.
  const Json& nodes = Array("nodes", "a list of [x, y, z] positions");
  num_nodes_ = static_cast<int>(nodes.size());
  if (num_nodes_ < 2) Fail("key 'nodes': " + std::to_string(num_nodes_) + " nodes; a structure needs at least 2");
  Positions x(3, num_nodes_);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const Json& p = nodes[i];
    if (!p.is_array() || p.size() != 3) FailAt("nodes", i, Describe(p) + "; must be [x, y, z]");
    for (int d = 0; d < 3; ++d) {
      if (!p[d].is_number()) FailAt("nodes", i, std::string("coordinate ") + "xyz"[d] + " = " + Describe(p[d]) + "; must be a number (m)");
      const double v = p[d].get<double>();
      if (!std::isfinite(v)) FailAt("nodes", i, std::string("coordinate ") + "xyz"[d] + " = " + FormatNumber(v) + "; must be finite");
      x(d, static_cast<int>(i)) = v;
    }
  }
  if (root.contains("node_names")) {
    const Json& names = Array("node_names", "a list of strings, one per node");
    if (names.size() != nodes.size()) {
      Fail("key 'node_names': " + std::to_string(names.size()) + " names for " + std::to_string(nodes.size()) +
           " nodes; must be one per node");
    }
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (!names[i].is_string() || names[i].get<std::string>().empty()) {
        FailAt("node_names", i, Describe(names[i]) + "; must be a non-empty string");
      }
      const std::string name = names[i].get<std::string>();
      if (!index_of_name_.emplace(name, static_cast<int>(i)).second) {
        FailAt("node_names", i, "'" + name + "' is a duplicate; node names must be unique");
      }
      names_.push_back(name);
    }
  } else {
    for (int i = 0; i < num_nodes_; ++i) {
      names_.push_back("n" + std::to_string(i));
      index_of_name_.emplace(names_.back(), i);
    }
  }

  // Rods.
  const std::vector<std::pair<int, int>> rod_pairs = Pairs("rods");
  const std::size_t num_rods = rod_pairs.size();
  std::vector<Rod> rods(num_rods);
  const Rod default_rod;
  for (std::size_t r = 0; r < num_rods; ++r) {
    rods[r].node_a = rod_pairs[r].first;
    rods[r].node_b = rod_pairs[r].second;
    rods[r].length = (x.col(rods[r].node_b) - x.col(rods[r].node_a)).norm();
    rods[r].mass = default_rod.mass;
    rods[r].radius = default_rod.radius;
  }
  if (root.contains("rod_lengths")) {
    const auto v = Numbers("rod_lengths", num_rods, "rod", "m");
    for (std::size_t r = 0; r < num_rods; ++r) rods[r].length = v[r];
  }
  if (root.contains("rod_masses")) {
    const auto v = Numbers("rod_masses", num_rods, "rod", "kg");
    for (std::size_t r = 0; r < num_rods; ++r) rods[r].mass = v[r];
  }
  if (root.contains("rod_radii")) {
    const auto v = Numbers("rod_radii", num_rods, "rod", "m");
    for (std::size_t r = 0; r < num_rods; ++r) rods[r].radius = v[r];
  }

  // Cables.
  const std::vector<std::pair<int, int>> cable_pairs = Pairs("cables");
  const std::size_t num_cables = cable_pairs.size();
  const auto rest_lengths = Numbers("rest_lengths", num_cables, "cable", "m");
  const auto stiffness = Numbers("stiffness", num_cables, "cable", "N/m");
  std::vector<Cable> cables(num_cables);
  for (std::size_t c = 0; c < num_cables; ++c) {
    cables[c] = {.node_a = cable_pairs[c].first, .node_b = cable_pairs[c].second,
                 .rest_length = rest_lengths[c], .stiffness = stiffness[c]};
  }

  if (root.contains("name") && !root.at("name").is_string()) {
    Fail("key 'name': " + Describe(root.at("name")) + "; must be a string");
  }
  // Masses and gravity (docs/masses-and-gravity.md).
  MassModel mass_model;
  if (root.contains("end_cap_masses")) {
    mass_model.end_cap_masses = Numbers("end_cap_masses", nodes.size(), "node", "kg");
  }
  if (root.contains("actuator_masses")) {
    mass_model.actuator_masses = Numbers("actuator_masses", num_cables, "cable", "kg");
  }
  if (root.contains("gravity")) {
    const Json& g = root.at("gravity");
    if (!g.is_array() || g.size() != 3) Fail("key 'gravity': " + Describe(g) + "; must be [gx, gy, gz] (m/s^2)");
    for (int d = 0; d < 3; ++d) {
      if (!g[d].is_number()) FailAt("gravity", d, Describe(g[d]) + "; must be a number (m/s^2)");
      mass_model.gravity[d] = g[d].get<double>();
      if (!std::isfinite(mass_model.gravity[d])) FailAt("gravity", d, FormatNumber(mass_model.gravity[d]) + " m/s^2; must be finite");
    }
  }
  if (root.contains("ground_friction")) {
    const Json& mu = root.at("ground_friction");
    if (!mu.is_number()) Fail("key 'ground_friction': " + Describe(mu) + "; must be a number (Coulomb coefficient)");
    mass_model.ground_friction = mu.get<double>();
  }

  std::optional<Structure> structure;
  try {
    structure.emplace(names_, std::move(x), std::move(rods), std::move(cables), std::move(mass_model));
  } catch (const std::invalid_argument& e) {
    Fail(e.what());
  }
  // A result file's model carries its closed faces; they are derived from the cables, so they
  // must be this structure's own.
  if (root.contains("closed_faces")) {
    Json faces = Json::array();
    for (const Face& face : structure->closed_faces()) faces.push_back(face.nodes);
    if (root.at("closed_faces") != faces) {
      Fail("key 'closed_faces': " + Describe(root.at("closed_faces")) + "; must be the closed faces of " +
           "the cables, " + Describe(faces) + " (or left out: they are derived)");
    }
  }
  return std::move(*structure);
}

// Compact JSON text with a space after each comma ("[0, 1]"), shortest round-trip doubles.
std::string SpacedText(const Json& j) {
  if (!j.is_array()) return j.dump();
  std::string out = "[";
  for (std::size_t i = 0; i < j.size(); ++i) out += (i ? ", " : "") + SpacedText(j[i]);
  return out + "]";
}

std::string NumberList(const std::vector<double>& values) { return SpacedText(Json(values)); }

[[noreturn]] void FailWith(const std::string& prefix, const std::string& message) {
  throw std::invalid_argument(prefix + ": " + message);
}

}  // namespace

std::string ModelToJson(const Structure& s) {
  const Json model = s;  // formfind/json.h: the one model writer
  std::string out = "{\n";
  bool first = true;
  for (const char* key : {"format", "version", "node_names", "nodes", "rods", "rod_lengths", "rod_masses",
                          "rod_radii", "cables", "rest_lengths", "stiffness"}) {
    out += first ? "" : ",\n";
    first = false;
    out += std::string("  \"") + key + "\": ";
    const Json& value = model.at(key);
    if (std::string(key) == "nodes") {  // one node per line
      out += "[\n";
      for (std::size_t i = 0; i < value.size(); ++i) {
        out += "    " + SpacedText(value[i]) + (i + 1 < value.size() ? ",\n" : "\n");
      }
      out += "  ]";
    } else if (std::string(key) == "node_names") {
      out += value.dump();
    } else {
      out += SpacedText(value);
    }
  }
  // The mass model only where it differs from the default (formfind/json.cc writes it so), so
  // that files of weightless models keep their text.
  for (const char* key : {"end_cap_masses", "actuator_masses", "gravity", "ground_friction"}) {
    if (model.contains(key)) out += std::string(",\n  \"") + key + "\": " + SpacedText(model.at(key));
  }
  return out + "\n}\n";
}

Structure ModelFromJson(const std::string& text, const std::string& source_name) {
  return ModelReader(source_name).Read(text);
}

Structure LoadModelJson(const std::string& path) { return ModelFromJson(ReadFile(path), path); }

void SaveModelJson(const std::string& path, const Structure& structure) {
  WriteFileAtomically(path, ModelToJson(structure));
}

std::string ForcesToJson(const Eigen::VectorXd& forces) {
  return "{\"forces\": " + NumberList(std::vector<double>(forces.data(), forces.data() + forces.size())) +
         "}\n";
}

Eigen::VectorXd ForcesFromJson(const std::string& text, int expected_size, const std::string& source_name) {
  const std::string prefix = "forces file '" + source_name + "'";
  const Json root = ParseJson(text, prefix);
  const std::string rule = "a forces file is {\"forces\": [...]} or a search result with "
                           "{\"best\": {\"forces\": [...]}}";
  if (!root.is_object()) FailWith(prefix, "the top level is " + Describe(root) + "; " + rule);
  const Json* list = nullptr;
  std::string key = "forces";
  if (root.contains("forces")) {
    list = &root.at("forces");
  } else if (root.contains("best") && root.at("best").is_object() && root.at("best").contains("forces")) {
    list = &root.at("best").at("forces");
    key = "best.forces";
  } else {
    FailWith(prefix, "no 'forces' list; " + rule);
  }
  if (!list->is_array()) FailWith(prefix, "key '" + key + "': " + Describe(*list) + "; must be a list of numbers (N)");
  if (expected_size >= 0 && static_cast<int>(list->size()) != expected_size) {
    FailWith(prefix, std::to_string(list->size()) + " values; the model has " + std::to_string(expected_size) +
         " cables in its cable order, and a forces file needs one value per cable");
  }
  Eigen::VectorXd forces(static_cast<Eigen::Index>(list->size()));
  for (std::size_t i = 0; i < list->size(); ++i) {
    const Json& v = (*list)[i];
    if (!v.is_number()) {
      FailWith(prefix, "key '" + key + "', index " + std::to_string(i) + ": " + Describe(v) + "; must be a number (N)");
    }
    const double f = v.get<double>();
    if (!std::isfinite(f)) {
      FailWith(prefix, "key '" + key + "', index " + std::to_string(i) + ": " + FormatNumber(f) + " N; must be finite");
    }
    forces[static_cast<Eigen::Index>(i)] = f;
  }
  return forces;
}

Eigen::VectorXd LoadForcesJson(const std::string& path, int expected_size) {
  return ForcesFromJson(ReadFile(path), expected_size, path);
}

}  // namespace tensegrity
