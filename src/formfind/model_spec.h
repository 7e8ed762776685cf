// One entry point for "which structure": a built-in name, a parametrised family or a file.
#pragma once

#include <string>

#include "formfind/ntrt_yaml.h"
#include "formfind/structure.h"

namespace tensegrity {

// Parameters for each kind of model spec; each applies only to its kind.
struct ModelLoadOptions {
  SixStrutOptions six_strut;  // for "six-strut" (defaults: Table 1 of the paper)
  PrismOptions prism;         // for "prism:N"; num_struts is replaced by N
  NtrtLoadOptions ntrt;       // for NTRT YAML files (.yaml, .yml)
  bool operator==(const ModelLoadOptions&) const = default;
};

// Loads the structure named by `spec`:
//   "six-strut"          the paper's six-strut ball, SixStrutBall(options.six_strut)
//   "prism:N"            a regular N-strut prism, RegularPrism(options.prism with num_struts = N);
//                        N a decimal integer in [3, 1000000]
//   PATH.yaml, PATH.yml  an NTRT structure file, LoadNtrtYaml(PATH, options.ntrt)
//   PATH.json            a native model file, LoadModelJson(PATH)
// (extensions are matched case-insensitively).
// Throws std::invalid_argument for any other spec, listing the accepted forms, for a bad N, and
// for whatever the chosen loader refuses; std::runtime_error when a file cannot be read.
Structure LoadModel(const std::string& spec, const ModelLoadOptions& options = {});

// The accepted forms, one per line, for --help texts and error messages.
std::string ModelSpecForms();

}  // namespace tensegrity
