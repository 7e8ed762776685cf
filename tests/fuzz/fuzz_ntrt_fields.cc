// Fuzz target: LoadNtrtYamlString on a valid four-node NTRT file whose fields (node names,
// coordinates, tags, builder classes and parameter values) come from the input, one field per
// line, unescaped. Unlike fuzz_ntrt_yaml, almost every input is well-formed YAML, so the fuzzer
// spends its time in the loader's checks and arithmetic (names in all their uses, overflowing or
// underflowing numbers, pretension against stiffness, tag matching). A missing line keeps the
// field's default, so the empty input is the valid file. The same checks as fuzz_ntrt_yaml: a
// structure that loads must be valid and survive the JSON round trip. With the environment
// variable TENSEGRITY_FUZZ_PRINT set, the YAML text is printed to stdout (to store a finding under
// tests/data/fuzz_regressions/ntrt_yaml/).
#include <cctype>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "formfind/model_json.h"
#include "formfind/ntrt_yaml.h"
#include "fuzz_util.h"

namespace {

// The file, with {i} standing for field i.
constexpr const char* kTemplate = R"(nodes:
  {0}: [{4}, {5}, {6}]
  {1}: [{7}, {8}, {9}]
  {2}: [{10}, {11}, {12}]
  {3}: [{13}, {14}, {15}]
pair_groups:
  {16}:
    - [{0}, {1}]
    - [{2}, {3}]
  {17}:
    - [{0}, {2}]
    - [{1}, {3}]
    - [{0}, {3}]
builders:
  {18}:
    class: {20}
    parameters: {{22}: {23}, {24}: {25}}
  {19}:
    class: {21}
    parameters: {{26}: {27}, {28}: {29}}
)";

// The fields' defaults, which make a valid file: node names (0-3), coordinates (4-15), pair group
// tags (16, 17), builder tags (18, 19), builder classes (20, 21), rod parameters (22-25) and
// cable parameters (26-29), names and values alternating.
// clang-format off
const std::vector<std::string> kDefaults = {
    "n0", "n1", "n2", "n3",
    "0", "0", "0",  "0", "10", "0",  "5", "0", "0",  "5", "10", "0",
    "rod", "string", "rod", "string",
    "tgRodInfo", "tgBasicActuatorInfo",
    "density", "2.0", "radius", "0.1",
    "stiffness", "100", "pretension", "10"};
// clang-format on

// kTemplate with every {i} replaced by fields[i].
std::string Expand(const std::vector<std::string>& fields) {
  std::string text;
  for (const char* p = kTemplate; *p;) {
    const char* close = *p == '{' ? std::strchr(p, '}') : nullptr;
    if (close && close - p >= 2 && close - p <= 3 &&
        std::isdigit(static_cast<unsigned char>(p[1]))) {
      text += fields[std::stoi(std::string(p + 1, close))];
      p = close + 1;
    } else {
      text += *p++;
    }
  }
  return text;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tensegrity;
  std::vector<std::string> fields = kDefaults;
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  std::string line;
  for (std::size_t i = 0; i < fields.size() && std::getline(in, line); ++i) fields[i] = line;
  const std::string text = Expand(fields);
  static const bool print = std::getenv("TENSEGRITY_FUZZ_PRINT") != nullptr;
  static std::string printed;  // libFuzzer may run an input file more than once: print it once
  if (print && size > 0 && text != printed) {
    std::fwrite(text.data(), 1, text.size(), stdout);
    printed = text;
  }
  std::optional<Structure> s;
  fuzz::LoadsOrRefuses([&] { s.emplace(LoadNtrtYamlString(text, {}, "fields.yaml")); });
  if (!s) return 0;
  fuzz::CheckValidStructure(*s, "NTRT load");
  fuzz::CheckSameStructure(*s, ModelFromJson(ModelToJson(*s), "round-trip.json"),
                           "NTRT load, then JSON round trip");
  return 0;
}
