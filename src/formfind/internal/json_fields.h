// Internal (not part of the public API): the field readers and writers behind every module's
// to_json/from_json (formfind/json.h, optim/json.h, search/json.h).
//
// Rules shared by every options and result struct:
// - to_json writes every field under its C++ name; enums as their ToString names; doubles that
//   are NaN or infinite as null (the null meaning of each field is documented beside it).
// - from_json starts from the value it is given (normally a default-constructed struct), reads
//   the keys that are present and ignores unknown ones, so a file written before a field existed
//   still reads (the field keeps its default). A key of the wrong type throws FieldError naming
//   the key path, the value and the rule ("key 'dr.time_step': "x" (string); must be a number").
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace tensegrity::internal {

using Json = nlohmann::json;

// std::invalid_argument whose message is "key '<path>': <rule>"; the path grows as the error
// travels out of nested objects.
class FieldError : public std::invalid_argument {
 public:
  FieldError(std::string path, std::string rule)
      : std::invalid_argument("key '" + path + "': " + rule), path_(std::move(path)), rule_(std::move(rule)) {}
  const std::string& path() const { return path_; }
  const std::string& rule() const { return rule_; }

 private:
  std::string path_;
  std::string rule_;
};

// A JSON value for messages: its compact text (at most ~40 characters) and its type.
inline std::string DescribeJson(const Json& j) {
  std::string text = j.is_structured() ? (j.is_array() ? "[...]" : "{...}") : j.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return text + " (" + j.type_name() + ")";
}

// A double as JSON: null for NaN and infinities.
inline Json JsonNumber(double value) {
  return std::isfinite(value) ? Json(value) : Json(nullptr);
}

inline Json JsonVector(const Eigen::VectorXd& values) {
  Json out = Json::array();
  for (Eigen::Index i = 0; i < values.size(); ++i) out.push_back(JsonNumber(values[i]));
  return out;
}

inline Json JsonNumbers(const std::vector<double>& values) {
  Json out = Json::array();
  for (double v : values) out.push_back(JsonNumber(v));
  return out;
}

// [[x, y, z], ...] for a 3 × n matrix.
inline Json JsonPoints(const Eigen::Matrix3Xd& positions) {
  Json out = Json::array();
  for (Eigen::Index i = 0; i < positions.cols(); ++i) {
    out.push_back({JsonNumber(positions(0, i)), JsonNumber(positions(1, i)), JsonNumber(positions(2, i))});
  }
  return out;
}

inline Json OptionalJson(const std::optional<int>& value) { return value ? Json(*value) : Json(nullptr); }
inline Json OptionalJson(const std::optional<double>& value) {
  return value ? JsonNumber(*value) : Json(nullptr);
}

// Throws FieldError unless `j` is an object (`what` names it: "solver options").
inline void RequireObject(const Json& j, const std::string& what) {
  if (!j.is_object()) throw FieldError(what, DescribeJson(j) + "; must be an object");
}

// A number, or null for `null_value` (NaN, or infinity for "no limit").
inline double NumberFromJson(const Json& v, const std::string& key,
                             double null_value = std::numeric_limits<double>::quiet_NaN()) {
  if (v.is_null()) return null_value;
  if (!v.is_number()) throw FieldError(key, DescribeJson(v) + "; must be a number or null");
  return v.get<double>();
}

inline void ReadField(const Json& j, const std::string& key, double* value,
                      double null_value = std::numeric_limits<double>::quiet_NaN()) {
  if (const auto it = j.find(key); it != j.end()) *value = NumberFromJson(*it, key, null_value);
}

inline void ReadField(const Json& j, const std::string& key, int* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (!it->is_number_integer() || it->get<long long>() < std::numeric_limits<int>::min() ||
      it->get<long long>() > std::numeric_limits<int>::max()) {
    throw FieldError(key, DescribeJson(*it) + "; must be an integer");
  }
  *value = it->get<int>();
}

inline void ReadField(const Json& j, const std::string& key, std::uint64_t* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (!it->is_number_unsigned()) throw FieldError(key, DescribeJson(*it) + "; must be an unsigned integer");
  *value = it->get<std::uint64_t>();
}

inline void ReadField(const Json& j, const std::string& key, bool* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (!it->is_boolean()) throw FieldError(key, DescribeJson(*it) + "; must be true or false");
  *value = it->get<bool>();
}

inline void ReadField(const Json& j, const std::string& key, std::string* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (!it->is_string()) throw FieldError(key, DescribeJson(*it) + "; must be a string");
  *value = it->get<std::string>();
}

// null (or absent, when the value was unset) is std::nullopt.
inline void ReadField(const Json& j, const std::string& key, std::optional<int>* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (it->is_null()) {
    value->reset();
    return;
  }
  int v = 0;
  ReadField(j, key, &v);
  *value = v;
}

inline void ReadField(const Json& j, const std::string& key, std::optional<double>* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (it->is_null()) {
    value->reset();
    return;
  }
  *value = NumberFromJson(*it, key);
}

inline std::vector<double> NumbersFromJson(const Json& v, const std::string& key,
                                           double null_value = std::numeric_limits<double>::quiet_NaN()) {
  if (!v.is_array()) throw FieldError(key, DescribeJson(v) + "; must be a list of numbers");
  std::vector<double> out;
  out.reserve(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    out.push_back(NumberFromJson(v[i], key + "[" + std::to_string(i) + "]", null_value));
  }
  return out;
}

inline void ReadField(const Json& j, const std::string& key, std::vector<double>* value) {
  if (const auto it = j.find(key); it != j.end()) *value = NumbersFromJson(*it, key);
}

inline void ReadField(const Json& j, const std::string& key, std::vector<int>* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (!it->is_array()) throw FieldError(key, DescribeJson(*it) + "; must be a list of integers");
  std::vector<int> out;
  for (std::size_t i = 0; i < it->size(); ++i) {
    int v = 0;
    ReadField(Json{{"v", (*it)[i]}}, "v", &v);  // same rule as a single integer
    out.push_back(v);
  }
  *value = std::move(out);
}

inline void ReadField(const Json& j, const std::string& key, std::vector<bool>* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (!it->is_array()) throw FieldError(key, DescribeJson(*it) + "; must be a list of booleans");
  std::vector<bool> out;
  for (std::size_t i = 0; i < it->size(); ++i) {
    if (!(*it)[i].is_boolean()) {
      throw FieldError(key + "[" + std::to_string(i) + "]", DescribeJson((*it)[i]) + "; must be true or false");
    }
    out.push_back((*it)[i].get<bool>());
  }
  *value = std::move(out);
}

inline void ReadField(const Json& j, const std::string& key, Eigen::VectorXd* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (it->is_null()) {  // "not computed"
    value->resize(0);
    return;
  }
  const std::vector<double> v = NumbersFromJson(*it, key);
  *value = Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

// [[x, y, z], ...] into a 3 × n matrix (null: empty).
inline void ReadField(const Json& j, const std::string& key, Eigen::Matrix3Xd* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (it->is_null()) {
    value->resize(3, 0);
    return;
  }
  if (!it->is_array()) throw FieldError(key, DescribeJson(*it) + "; must be a list of [x, y, z] points");
  Eigen::Matrix3Xd out(3, static_cast<Eigen::Index>(it->size()));
  for (std::size_t i = 0; i < it->size(); ++i) {
    const std::string where = key + "[" + std::to_string(i) + "]";
    const std::vector<double> p = NumbersFromJson((*it)[i], where);
    if (p.size() != 3) throw FieldError(where, DescribeJson((*it)[i]) + "; must be [x, y, z]");
    out.col(static_cast<Eigen::Index>(i)) = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  *value = std::move(out);
}

// An enum by its ToString name; `from_string` throws std::invalid_argument listing the names.
template <typename Enum>
void ReadEnum(const Json& j, const std::string& key, Enum* value, Enum (*from_string)(const std::string&)) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (!it->is_string()) throw FieldError(key, DescribeJson(*it) + "; must be a string");
  try {
    *value = from_string(it->get<std::string>());
  } catch (const FieldError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    throw FieldError(key, e.what());
  }
}

// A nested struct through its from_json; errors name the path ("dr.time_step").
template <typename T>
void ReadObject(const Json& j, const std::string& key, T* value) {
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return;
  RequireObject(*it, key);
  try {
    from_json(*it, *value);
  } catch (const FieldError& e) {
    throw FieldError(key + "." + e.path(), e.rule());
  }
}

}  // namespace tensegrity::internal
