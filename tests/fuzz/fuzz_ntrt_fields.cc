// Fuzz target: LoadNtrtYamlString on a valid four-node NTRT file whose fields (node names,
// coordinates, tags, builder classes and parameter values) come from the input, one field per
// line, unescaped. Unlike fuzz_ntrt_yaml, almost every input is well-formed YAML, so the fuzzer
// spends its time in the loader's checks and arithmetic (names in all their uses, overflowing or
// underflowing numbers, pretension against stiffness, tag matching). A missing line keeps the
// field's default, so the empty input is the valid file. The same checks as fuzz_ntrt_yaml: a
// structure that loads must be valid and survive the JSON round trip. With the environment
// variable TENSEGRITY_FUZZ_PRINT set, the YAML text is printed to stdout (to store a finding under
// tests/data/fuzz_regressions/ntrt_yaml/).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "formfind/model_json.h"
#include "formfind/ntrt_yaml.h"
#include "fuzz_util.h"

namespace {

// The fields in input order, with their defaults (the file they make is valid).
const std::vector<std::string>& Defaults() {
  static const std::vector<std::string> defaults = {
      "n0", "n1", "n2", "n3",                                    // 0-3: node names
      "0", "0", "0", "0", "10", "0", "5", "0", "0", "5", "10", "0",  // 4-15: coordinates
      "rod", "string",                                           // 16-17: pair group tags
      "rod", "string",                                           // 18-19: builder tags
      "tgRodInfo", "tgBasicActuatorInfo",                        // 20-21: classes
      "density", "2.0", "radius", "0.1",                         // 22-25: rod parameters
      "stiffness", "100", "pretension", "10"};                   // 26-29: cable parameters
  return defaults;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tensegrity;
  std::vector<std::string> f = Defaults();
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  std::string line;
  for (std::size_t i = 0; i < f.size() && std::getline(in, line); ++i) f[i] = line;
  const std::string text =
      "nodes:\n"
      "  " + f[0] + ": [" + f[4] + ", " + f[5] + ", " + f[6] + "]\n"
      "  " + f[1] + ": [" + f[7] + ", " + f[8] + ", " + f[9] + "]\n"
      "  " + f[2] + ": [" + f[10] + ", " + f[11] + ", " + f[12] + "]\n"
      "  " + f[3] + ": [" + f[13] + ", " + f[14] + ", " + f[15] + "]\n"
      "pair_groups:\n"
      "  " + f[16] + ":\n    - [" + f[0] + ", " + f[1] + "]\n    - [" + f[2] + ", " + f[3] + "]\n"
      "  " + f[17] + ":\n    - [" + f[0] + ", " + f[2] + "]\n    - [" + f[1] + ", " + f[3] + "]\n"
      "    - [" + f[0] + ", " + f[3] + "]\n"
      "builders:\n"
      "  " + f[18] + ":\n    class: " + f[20] + "\n    parameters: {" + f[22] + ": " + f[23] + ", " + f[24] +
      ": " + f[25] + "}\n"
      "  " + f[19] + ":\n    class: " + f[21] + "\n    parameters: {" + f[26] + ": " + f[27] + ", " + f[28] +
      ": " + f[29] + "}\n";
  static const bool print = std::getenv("TENSEGRITY_FUZZ_PRINT") != nullptr;
  if (print && size > 0) std::fwrite(text.data(), 1, text.size(), stdout);
  std::optional<Structure> s;
  fuzz::LoadsOrRefuses([&] { s.emplace(LoadNtrtYamlString(text, {}, "fields.yaml")); });
  if (!s) return 0;
  fuzz::CheckValidStructure(*s, "NTRT load");
  fuzz::CheckSameStructure(*s, ModelFromJson(ModelToJson(*s), "round-trip.json"), "NTRT load, then JSON round trip");
  return 0;
}
