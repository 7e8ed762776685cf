// The toolkit's native JSON files: a structure model that round-trips exactly, and actuation
// forces. The JSON library is an implementation detail; nothing here exposes it.
//
// Model schema (format "tensegrity-model", version 1), SI units:
//   {
//     "format": "tensegrity-model",      required, exactly this string
//     "version": 1,                      required, exactly 1
//     "node_names": ["n0", ...],         optional; #nodes unique non-empty strings (default n0, n1, ...)
//     "nodes": [[x, y, z], ...],         required; start positions, m, #nodes ≥ 2
//     "rods": [[a, b], ...],             required; node indices (0-based) or node names
//     "rod_lengths": [...],              optional; m, one per rod (default: the start distance)
//     "rod_masses": [...],               optional; kg, one per rod (default 1 kg)
//     "rod_radii": [...],                optional; m, one per rod (default 0.00635 m)
//     "cables": [[a, b], ...],           required; node indices or names
//     "rest_lengths": [...],             required; m, one per cable
//     "stiffness": [...],                required; N/m, one per cable
//     "name": "...",                     optional; ignored (result files name their model)
//     "closed_faces": [[a, b, c], ...]   optional; must be the faces the cables close (result
//                                        files carry them; they are derived, never an input)
//   }
// The order of "cables" is the cable order (the order of a forces vector). Any other key is an
// error (it is most likely a misspelt optional key). So the `model` object of a result file
// (docs/results.md) is a model too. ModelToJson writes every key but the last two, with doubles
// in the shortest form that parses back to the same bits, so Save then Load gives a Structure
// equal bit for bit.
//
// Forces schema: {"forces": [f0, f1, ...]} (N, one per cable, in the model's cable order). A
// search result file {"best": {"forces": [...]}, ...} is accepted too, so a search result can be
// fed to `solve`; a top-level "forces" wins when both are present. Other keys are ignored.
#pragma once

#include <string>

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity {

// The model as JSON text (the schema above; the value is formfind/json.h's to_json(Structure)),
// one node per line, newline-terminated.
// Throws std::invalid_argument when a node name is not valid UTF-8 (JSON text must be).
std::string ModelToJson(const Structure& structure);

// Parses a model. `source_name` (a path, or "<string>") starts every message.
// Throws std::invalid_argument naming the source, the key, the index, the value and the rule for:
// JSON syntax errors (with line and column), a duplicate key, a missing key, an unknown key, a
// wrong format or version, a value of the wrong type, a list of the wrong length, a node index out
// of range or an unknown node name, a non-integer index, a non-finite number; and anything the
// Structure constructor refuses (rods not isolated, rest length <= 0, ...).
Structure ModelFromJson(const std::string& text, const std::string& source_name = "<string>");

// ReadFile + ModelFromJson (std::runtime_error when the file cannot be read).
Structure LoadModelJson(const std::string& path);

// ModelToJson + WriteFileAtomically (std::runtime_error when the file cannot be written).
void SaveModelJson(const std::string& path, const Structure& structure);

// {"forces": [...]} with doubles written to round-trip exactly, newline-terminated.
std::string ForcesToJson(const Eigen::VectorXd& forces);

// Parses a forces file (schema above). expected_size >= 0 is the number of cables the forces are
// for; a negative expected_size accepts any length. Throws std::invalid_argument naming the
// source and the rule for: JSON syntax errors, no "forces" list (nor "best": {"forces": ...}),
// the wrong number of values ("forces file X: 23 values; the model has 24 cables in its cable
// order"), an entry that is not a number or not finite. The range of the forces is not checked
// here (that is the problem's business).
Eigen::VectorXd ForcesFromJson(const std::string& text, int expected_size,
                               const std::string& source_name = "<string>");

// ReadFile + ForcesFromJson (std::runtime_error when the file cannot be read).
Eigen::VectorXd LoadForcesJson(const std::string& path, int expected_size);

}  // namespace tensegrity
