// Fuzz target: ModelFromJson on arbitrary text (formfind/model_json.h). A model it returns must
// be valid, and ModelToJson -> ModelFromJson must give it back bit for bit (the documented round
// trip; an exception there is a finding too).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "formfind/model_json.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tensegrity;
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::optional<Structure> s;
  fuzz::LoadsOrRefuses([&] { s.emplace(ModelFromJson(text, "fuzz.json")); });
  if (!s) return 0;
  fuzz::CheckValidStructure(*s, "model load");
  const std::string saved = ModelToJson(*s);
  const Structure again = ModelFromJson(saved, "round-trip.json");
  fuzz::CheckSameStructure(*s, again, "model load, then JSON round trip");
  if (ModelToJson(again) != saved)
    fuzz::Finding("ModelToJson is not a fixed point of the round trip");
  return 0;
}
