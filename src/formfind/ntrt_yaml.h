// Loader for structure files in the YAML format of the NASA Tensegrity Robotics Toolkit (NTRTsim),
// the format its users already write (/work/shared/models/README.md; NTRT's
// src/yamlbuilder/TensegrityModel.cpp is the reference implementation).
//
// The format:
//   nodes:        name -> [x, y, z]                 (y is up in NTRT)
//   pair_groups:  tags -> list of [node, node]      (a key with spaces carries several tags)
//   builders:     tags -> {class: C, parameters: {name: value, ...}}
// A builder matches a pair group when the group's tags include all of the builder's tags (NTRT's
// tgTagSearch). Each pair group must match exactly one builder; its class decides what the pairs
// become:
//   tgRodInfo                             -> rods   (parameters density, radius; friction,
//                                                    roll_friction, restitution are accepted and
//                                                    unused)
//   tgBasicActuatorInfo, tgBasicContactCableInfo,
//   tgKinematicActuatorInfo, tgKinematicContactCableInfo
//                                         -> cables (parameters stiffness, pretension; damping,
//                                                    max_tension, target_velocity and the other
//                                                    NTRT parameters are accepted and unused)
// Parameters a builder leaves out take NTRT's defaults (TensegrityModel.h): rod radius 0.5,
// density 1.0; cable stiffness 1000, pretension 0. A parameter NTRT does not know is an error, as
// in NTRT. Unlike NTRT, a pair group with no matching builder is an error even for the tags "rod"
// and "string" (NTRT silently falls back to default builders for those two): state the
// parameters. `substructures:` and `bond_groups:` (composition of files) are not supported and
// are refused with a message; any other top-level key is an error too.
//
// What is built:
//   nodes   in file order, named as in the file;
//   rods    in file order (pair groups in order, pairs in order): length = the distance between
//           the two nodes, mass = density × π radius² × length (NTRT's tgRod), radius from the
//           builder;
//   cables  in file order: rest length = start length − pretension / stiffness (NTRT's
//           tgBasicActuator: the cable starts at `pretension` newtons of tension), which must come
//           out > 0; stiffness from the builder. The start length is the node-to-node distance
//           (NTRT anchors cables on the rod surfaces, so its start lengths can differ from ours by
//           up to the two rod radii). With stiffness 0 the pretension must be 0 and the rest length
//           is the start length.
//
// Units. A file is read in a consistent unit system whose length unit is `length_scale` metres,
// with kilograms and seconds: NTRT files "scaled by 10" are in decimetres (length_scale = 0.1).
// Hence, on loading:
//   coordinates, radii, rod lengths, rest lengths   × length_scale          (unit → m)
//   density × π r² L computed in file units          is the mass in kg      (no rescaling)
//   stiffness (kg/s², i.e. N/m)                      unchanged              (independent of length)
//   forces: pretension (kg·unit/s²)                  × length_scale         (→ N)
// so rest length = (L − P/k)_file × length_scale = L_m − P_N / k. These are exactly the
// conversions the comments in NTRT's 6BarSphere.yaml give ("radius 0.019 m scaled by 10",
// "stiffness N/m no scaling required", "pretension N scaled by 10", "density kg/m³ scaled by
// 1/10³").
#pragma once

#include <optional>
#include <string>

#include "formfind/structure.h"

namespace tensegrity {

struct NtrtLoadOptions {
  // Metres per length unit of the file, > 0, finite. 1 for files in metres; 0.1 for NTRT files
  // "scaled by 10" (decimetres). Scales lengths and forces as described above.
  double length_scale = 1.0;
  // Rotate NTRT's y-up frame into the toolkit's z-up frame: (x, y, z) -> (x, −z, y), a proper
  // rotation of +90° about x. false keeps the file's coordinates as they are.
  bool y_up_to_z_up = true;
  // Overrides, in SI units after scaling; unset keeps the file's values.
  std::optional<double> stiffness;    // N/m, >= 0: the stiffness of every cable
  std::optional<double> pretension;   // N, >= 0: every cable's pretension (in the rest-length rule)
  std::optional<double> rest_length;  // m, > 0: every cable's rest length (pretension then unused)
  std::optional<double> rod_mass;     // kg, > 0: every rod's mass instead of density × π r² L
  std::optional<double> rod_radius;   // m, >= 0: every rod's radius (geometry only; the mass
                                      // still uses the builder's radius unless rod_mass is set)
  // Point masses NTRT files do not describe (docs/masses-and-gravity.md), kg, >= 0; unset: none.
  std::optional<double> end_cap_mass;   // at every node
  std::optional<double> actuator_mass;  // on every cable, lumped half onto each end
  bool IsValid(std::string* why) const;
  bool operator==(const NtrtLoadOptions&) const = default;
};

// Loads the NTRT YAML file at `path` (see the top of this file for the format and rules).
// Throws std::runtime_error when the file cannot be read, and std::invalid_argument when its
// content is bad or the options are invalid; every message names the file, the line where known,
// the item (node, pair, tag, builder, parameter), its value and the rule: YAML syntax errors (with
// line and column), unknown or unsupported top-level keys, a node that is not three finite
// numbers, a duplicate node name, a node name that is not valid UTF-8, a pair that is not two
// known node names, a pair joining a node to itself, a pair given twice, a pair group matching no
// builder or several, an unsupported builder class or parameter, a negative stiffness,
// pretension, radius or density, a cable whose rest length comes out <= 0, a node on no rod or on
// several (not a tensegrity of isolated rods).
Structure LoadNtrtYaml(const std::string& path, const NtrtLoadOptions& options = {});

// The same for YAML text already in memory; `source_name` stands for the file in messages.
Structure LoadNtrtYamlString(const std::string& text, const NtrtLoadOptions& options = {},
                             const std::string& source_name = "<string>");

}  // namespace tensegrity
