// JSON of the executable-step checks (step/step_check.h): the report of one check and the
// options it ran with, as the CLI's result files record them (docs/cli.md).
#pragma once

#include <nlohmann/json.hpp>

#include "step/step_check.h"

namespace tensegrity {

// The conventions of formfind/json.h: every field under its C++ name, NaN as null, unknown keys
// ignored, missing keys keep their value, a wrong type throws std::invalid_argument naming the
// key path and the rule. StepStart: actuation as a list, positions as [[x, y, z], ...].
void to_json(nlohmann::json& j, const RampOptions& options);
void from_json(const nlohmann::json& j, RampOptions& options);
void to_json(nlohmann::json& j, const StepStart& start);
void from_json(const nlohmann::json& j, StepStart& start);
void to_json(nlohmann::json& j, const RobustnessOptions& options);
void from_json(const nlohmann::json& j, RobustnessOptions& options);
void to_json(nlohmann::json& j, const LandingMasses& masses);
void from_json(const nlohmann::json& j, LandingMasses& masses);
void to_json(nlohmann::json& j, const StepCheckOptions& options);
void from_json(const nlohmann::json& j, StepCheckOptions& options);
void to_json(nlohmann::json& j, const StepReport& report);
void from_json(const nlohmann::json& j, StepReport& report);

// The report of the step checks: which checks were on ("checks"), the verdict ("passed",
// "failures"), the scored face and edge, and every margin grouped as "standing",
// "reachability", "tipping", "robustness" and "cable_stroke". NaN fields are written as null.
nlohmann::json StepReportJson(const StepReport& report);

// The options of the step checks (for a result's record of how it was made): which checks ran,
// `min_node_height` (m, the checker's resolved value; NaN as null), the tolerances, whether the
// ramp starts from a given state, the robustness errors and sample count, whether a weightless
// structure's landing is checked under landing masses ("landing"; with gravity the viability is
// always checked, under the model's own masses), which ("landing_masses") or why not
// ("landing_note"); the samples' seed
// only where there are samples (so that a record of per-candidate checks does not change with
// the run's seed).
nlohmann::json StepCheckOptionsJson(const StepCheckOptions& options, double min_node_height);

}  // namespace tensegrity
