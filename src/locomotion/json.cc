#include "locomotion/json.h"

#include "step/json.h"

#include <string>
#include <vector>

#include "formfind/internal/json_fields.h"

namespace tensegrity::locomotion {
namespace {

using nlohmann::json;
using internal::FieldError;
using internal::JsonNumber;
using internal::ReadField;

json JsonPoint(const Eigen::Vector2d& p) { return json::array({JsonNumber(p.x()), JsonNumber(p.y())}); }

// [x, y] into a 2-vector; throws FieldError naming the key otherwise.
void ReadPoint(const json& j, const std::string& key, Eigen::Vector2d* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  const std::vector<double> p = internal::NumbersFromJson(*it, key);
  if (p.size() != 2) throw FieldError(key, internal::DescribeJson(*it) + "; must be [x, y], m");
  *value = Eigen::Vector2d(p[0], p[1]);
}

void ReadNames(const json& j, const std::string& key, std::vector<std::string>* value) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  if (!it->is_array()) throw FieldError(key, internal::DescribeJson(*it) + "; must be a list of names");
  std::vector<std::string> out;
  for (std::size_t i = 0; i < it->size(); ++i) {
    std::string name;
    const std::string where = key + "[" + std::to_string(i) + "]";
    ReadField(json{{where, (*it)[i]}}, where, &name);
    out.push_back(std::move(name));
  }
  *value = std::move(out);
}

}  // namespace

void to_json(json& j, const StepLibraryOptions& o) {
  j = {{"strategies", o.strategies},
       {"config", o.config},
       {"max_evaluations", o.max_evaluations},
       {"seed", o.seed},
       {"threads", o.threads},
       {"force_min", JsonNumber(o.force_min)},
       {"force_max", JsonNumber(o.force_max)},
       {"min_node_height", JsonNumber(o.min_node_height)},
       {"check_steps", o.check_steps},
       {"robustness", o.robustness}};
}

void from_json(const json& j, StepLibraryOptions& o) {
  internal::RequireObject(j, "step library options");
  ReadNames(j, "strategies", &o.strategies);
  internal::ReadObject(j, "config", &o.config);
  ReadField(j, "max_evaluations", &o.max_evaluations);
  ReadField(j, "seed", &o.seed);
  ReadField(j, "threads", &o.threads);
  ReadField(j, "force_min", &o.force_min);
  ReadField(j, "force_max", &o.force_max);
  ReadField(j, "min_node_height", &o.min_node_height);
  if (j.contains("check_steps")) ReadField(j, "check_steps", &o.check_steps);
  if (j.contains("robustness")) internal::ReadObject(j, "robustness", &o.robustness);
}

void to_json(json& j, const PlanOptions& o) {
  j = {{"start_face", o.start_face},
       {"start_position", JsonPoint(o.start_position)},
       {"start_heading", JsonNumber(o.start_heading)},
       {"goal", JsonPoint(o.goal)},
       {"tolerance", JsonNumber(o.tolerance)},
       {"max_expansions", o.max_expansions},
       {"position_resolution", JsonNumber(o.position_resolution)},
       {"heading_resolution", JsonNumber(o.heading_resolution)}};
}

void from_json(const json& j, PlanOptions& o) {
  internal::RequireObject(j, "plan options");
  ReadField(j, "start_face", &o.start_face);
  ReadPoint(j, "start_position", &o.start_position);
  ReadField(j, "start_heading", &o.start_heading);
  ReadPoint(j, "goal", &o.goal);
  ReadField(j, "tolerance", &o.tolerance);
  ReadField(j, "max_expansions", &o.max_expansions);
  ReadField(j, "position_resolution", &o.position_resolution);
  ReadField(j, "heading_resolution", &o.heading_resolution);
}

}  // namespace tensegrity::locomotion
