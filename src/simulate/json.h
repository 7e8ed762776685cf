// JSON serialisation of simulate's options (nlohmann::json's ADL hooks; the conventions of
// formfind/json.h: every field under its C++ name, enums as their ToString names, NaN as null,
// unknown keys ignored, missing keys keep their value, a wrong type throws std::invalid_argument
// naming the key path, the value and the rule).
#pragma once

#include <nlohmann/json.hpp>

#include "simulate/mjcf_export.h"
#include "simulate/mujoco_model.h"
#include "simulate/step_simulation.h"

namespace tensegrity {

void to_json(nlohmann::json& j, MujocoIntegrator value);
void from_json(const nlohmann::json& j, MujocoIntegrator& value);
// node_masses as a list (kg; [] for none), predicted_face as three node indices or null,
// start_positions as [[x, y, z], ...] ([] when computed by dynamic relaxation).
void to_json(nlohmann::json& j, const StepSimulationOptions& options);
void from_json(const nlohmann::json& j, StepSimulationOptions& options);
// physics as the StepSimulationOptions above.
void to_json(nlohmann::json& j, const MjcfExportOptions& options);
void from_json(const nlohmann::json& j, MjcfExportOptions& options);

// The `simulation` record of a `tensegrity simulate` result file (docs/results.md): the result's
// fields with units in their keys ("tipping_time_s"), null where not computed, the structure's rods
// and cables as node pairs, and the samples (t, actuation_fraction, center_of_mass, nodes). Written
// only (files are read by scripts/simulation_figure.py).
nlohmann::json StepSimulationRecordJson(const Structure& structure, const StepSimulationResult& result);

}  // namespace tensegrity
