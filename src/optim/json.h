// JSON serialisation of optim's options (nlohmann::json's ADL hooks; the conventions of
// formfind/json.h: every field under its C++ name, enums as their ToString names, unknown keys
// ignored, missing keys keep their value, a wrong type throws std::invalid_argument naming the
// key path and the rule).
#pragma once

#include <nlohmann/json.hpp>

#include "formfind/json.h"
#include "optim/ceres_solver.h"
#include "optim/equilibrium_solvers.h"
#include "optim/grounded_statics.h"
#include "optim/implicit_gradient.h"
#include "optim/newton_solver.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {

void to_json(nlohmann::json& j, LinearSolverType value);
void from_json(const nlohmann::json& j, LinearSolverType& value);

void to_json(nlohmann::json& j, const NewtonSolverOptions& options);
void from_json(const nlohmann::json& j, NewtonSolverOptions& options);
void to_json(nlohmann::json& j, const CeresSolverOptions& options);
void from_json(const nlohmann::json& j, CeresSolverOptions& options);
void to_json(nlohmann::json& j, GroundContact value);
void from_json(const nlohmann::json& j, GroundContact& value);
// support_nodes as a list of three node indices.
void to_json(nlohmann::json& j, const GroundedStaticsOptions& options);
void from_json(const nlohmann::json& j, GroundedStaticsOptions& options);
void to_json(nlohmann::json& j, const SensitivityOptions& options);
void from_json(const nlohmann::json& j, SensitivityOptions& options);
// {"dr": ..., "newton": ..., "ceres": ...}: every solver's options.
void to_json(nlohmann::json& j, const EquilibriumSolverOptions& options);
void from_json(const nlohmann::json& j, EquilibriumSolverOptions& options);

// The options of the solver `name` alone ("dr", "newton" or "ceres"; an empty object for any
// other name): what a result file records as solver.options.
nlohmann::json SolverOptionsJson(const std::string& name, const EquilibriumSolverOptions& options);

}  // namespace tensegrity
