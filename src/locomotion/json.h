// JSON serialisation of locomotion's options (nlohmann::json's ADL hooks; the conventions of
// formfind/json.h: every field under its C++ name, NaN as null, unknown keys ignored, missing keys
// keep their value, a wrong type throws std::invalid_argument naming the key path, the value and
// the rule).
#pragma once

#include <nlohmann/json.hpp>

#include "locomotion/planner.h"
#include "locomotion/step_library.h"
#include "search/json.h"

namespace tensegrity::locomotion {

// strategies (a list of registered names), config (search/json.h's StrategyConfig), the budget,
// seed, threads, force box and min_node_height (null: NaN, the largest rod radius).
void to_json(nlohmann::json& j, const StepLibraryOptions& options);
void from_json(const nlohmann::json& j, StepLibraryOptions& options);
// start_position and goal as [x, y], m; tolerance null: NaN (half the longest roll).
void to_json(nlohmann::json& j, const PlanOptions& options);
void from_json(const nlohmann::json& j, PlanOptions& options);

}  // namespace tensegrity::locomotion
