// Fuzz target: LoadNtrtYamlString on arbitrary text (formfind/ntrt_yaml.h). A structure it
// returns must be valid and must survive ModelToJson -> ModelFromJson bit for bit (an exception
// there is a finding too); text that loads is also loaded with non-default options (scaling,
// no frame rotation, every override), which reach other code.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "formfind/model_json.h"
#include "formfind/ntrt_yaml.h"
#include "fuzz_util.h"

namespace {

std::optional<tensegrity::Structure> Load(const std::string& text,
                                          const tensegrity::NtrtLoadOptions& options) {
  std::optional<tensegrity::Structure> s;
  tensegrity::fuzz::LoadsOrRefuses(
      [&] { s.emplace(tensegrity::LoadNtrtYamlString(text, options, "fuzz.yaml")); });
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tensegrity;
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::optional<Structure> s = Load(text, {});
  if (!s) return 0;
  fuzz::CheckValidStructure(*s, "NTRT load");
  fuzz::CheckSameStructure(*s, ModelFromJson(ModelToJson(*s), "round-trip.json"),
                           "NTRT load, then JSON round trip");

  if (const auto tiny = Load(text, {.length_scale = 1e-300, .y_up_to_z_up = false})) {
    fuzz::CheckValidStructure(*tiny, "NTRT load, length_scale 1e-300");
  }
  if (const auto overridden = Load(text, {.length_scale = 0.1,
                                          .stiffness = 0.0,
                                          .pretension = 0.0,
                                          .rod_mass = 2.0,
                                          .rod_radius = 0.0})) {
    fuzz::CheckValidStructure(*overridden, "NTRT load, overrides");
    if (overridden->num_cables() != s->num_cables())
      fuzz::Finding("overrides changed the number of cables");
  }
  return 0;
}
