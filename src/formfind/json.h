// JSON serialisation of formfind's options and results: nlohmann::json's ADL hooks, so that
// `nlohmann::json j = options;` and `j.get<DynamicRelaxationOptions>()` work, plus the one writer
// of a structure model. docs/results.md describes the files built from these.
//
// Every to_json writes every field, under its C++ name (EquilibriumResult::positions as
// "nodes", the name result files have always used); enums as their ToString names; a NaN or
// infinite double as null (each field's comment says which it means). Every from_json reads the
// keys present into the value it is given and ignores unknown keys, so files written before a
// field existed still read; a key of the wrong type throws std::invalid_argument naming the key
// path, the value and the rule ("key 'time_step': "x" (string); must be a number or null").
// from_json checks types only: call IsValid on what it returns.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "formfind/dynamic_relaxation.h"
#include "formfind/equilibrium.h"
#include "formfind/evaluation.h"
#include "formfind/model_spec.h"
#include "formfind/ntrt_yaml.h"
#include "formfind/structure.h"
#include "formfind/tower.h"

namespace tensegrity {

// Enums, as their ToString names.
void to_json(nlohmann::json& j, RodConstraint value);
void from_json(const nlohmann::json& j, RodConstraint& value);
void to_json(nlohmann::json& j, MassScheme value);
void from_json(const nlohmann::json& j, MassScheme& value);
void to_json(nlohmann::json& j, EquilibriumTermination value);
void from_json(const nlohmann::json& j, EquilibriumTermination& value);
void to_json(nlohmann::json& j, Stability value);
void from_json(const nlohmann::json& j, Stability& value);
// Inverse of ToString(Stability): "not_computed", "stable", "unstable"; throws
// std::invalid_argument naming the valid values.
Stability StabilityFromString(const std::string& name);

// Options.
void to_json(nlohmann::json& j, const DynamicRelaxationOptions& options);
void from_json(const nlohmann::json& j, DynamicRelaxationOptions& options);
// "start" is [[x, y, z], ...] ([] for the structure's initial positions); time_limit_s null is
// infinity (no limit).
void to_json(nlohmann::json& j, const SolveOptions& options);
void from_json(const nlohmann::json& j, SolveOptions& options);
// support_face / target_edge null when unset.
void to_json(nlohmann::json& j, const EvaluationOptions& options);
void from_json(const nlohmann::json& j, EvaluationOptions& options);
void to_json(nlohmann::json& j, const SixStrutOptions& options);
void from_json(const nlohmann::json& j, SixStrutOptions& options);
void to_json(nlohmann::json& j, const PrismOptions& options);
void from_json(const nlohmann::json& j, PrismOptions& options);
void to_json(nlohmann::json& j, const TowerOptions& options);
void from_json(const nlohmann::json& j, TowerOptions& options);
// The std::optional overrides are null when unset.
void to_json(nlohmann::json& j, const NtrtLoadOptions& options);
void from_json(const nlohmann::json& j, NtrtLoadOptions& options);
void to_json(nlohmann::json& j, const ModelLoadOptions& options);
void from_json(const nlohmann::json& j, ModelLoadOptions& options);

// Results. EquilibriumResult: termination, message, converged (derived, written only), nodes
// (the positions), iterations, energy_peaks, residual, max_rod_length_error,
// max_rod_length_error_during_run, stability, cable_lengths, cable_tensions, rod_compressions,
// wall_time_s, and trace (absent when not recorded).
void to_json(nlohmann::json& j, const EquilibriumTrace& trace);
void from_json(const nlohmann::json& j, EquilibriumTrace& trace);
void to_json(nlohmann::json& j, const EquilibriumResult& result);
void from_json(const nlohmann::json& j, EquilibriumResult& result);
// Evaluation: score, face, edge, center_of_mass, distances; when not scored (face < 0) all null.
void to_json(nlohmann::json& j, const Evaluation& evaluation);
void from_json(const nlohmann::json& j, Evaluation& evaluation);
// MassModel: every field under its name (gravity as [gx, gy, gz]); a model file writes these keys
// only where they differ from the default (to_json(Structure)).
void to_json(nlohmann::json& j, const MassModel& model);
void from_json(const nlohmann::json& j, MassModel& model);

// RodClearance: {"gap": g, "rods": [a, b]}; null when no pair was measured (rod_a < 0).
void to_json(nlohmann::json& j, const RodClearance& clearance);
void from_json(const nlohmann::json& j, RodClearance& clearance);

// A structure as a model object, the schema of formfind/model_json.h (format, version,
// node_names, nodes, rods, rod_lengths, rod_masses, rod_radii, cables, rest_lengths, stiffness;
// doubles round-trip exactly). ModelToJson lays this value out as text. Throws
// std::invalid_argument when a node name is not valid UTF-8. There is no from_json (a Structure
// has no empty state): ModelFromJson reads a model.
void to_json(nlohmann::json& j, const Structure& structure);

// The `model` object of a result file: the model object above plus "name" (`name`, e.g. the
// --model argument) and "closed_faces" (node index triples). ModelFromJson reads it back (it
// accepts "name", and "closed_faces" when they are the structure's own).
nlohmann::json ModelRecordJson(const Structure& structure, const std::string& name);

// One equilibrium as result files write it (docs/results.md): the EquilibriumResult above, then
// "forces" (the actuation, N per cable), the evaluation's keys, "face_nodes" (the scored face's
// node triple, or null), "rod_clearance" and "rest_lengths" (the structure's, per cable).
// `evaluation` and `clearance` may be null (written as null). Sizes must match the structure.
nlohmann::json EquilibriumRecordJson(const Structure& structure, const Eigen::VectorXd& forces,
                                     const EquilibriumResult& equilibrium, const Evaluation* evaluation,
                                     const RodClearance* clearance);

// Text of a result document: one-space indentation, shortest round-trip doubles, newline at the
// end.
std::string DumpJson(const nlohmann::json& document);

}  // namespace tensegrity
