// Fuzz target: ForcesFromJson on arbitrary text (formfind/model_json.h), with any length accepted
// and with a fixed expected length. Forces it returns must be finite, and ForcesToJson ->
// ForcesFromJson must give them back bit for bit (an exception there is a finding too).
#include <cstddef>
#include <cstdint>
#include <string>

#include "formfind/model_json.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tensegrity;
  const std::string text(reinterpret_cast<const char*>(data), size);
  Eigen::VectorXd forces;
  const bool loaded = fuzz::LoadsOrRefuses([&] { forces = ForcesFromJson(text, -1, "fuzz.json"); });
  // The 24 cables of the six-strut ball: accepted exactly when the list has 24 values.
  const bool loaded_24 = fuzz::LoadsOrRefuses([&] { ForcesFromJson(text, 24, "fuzz.json"); });
  if (loaded_24 != (loaded && forces.size() == 24)) {
    fuzz::Finding(std::string("expected_size 24: ") + (loaded_24 ? "accepted" : "refused") +
                  ", while any length gave " +
                  (loaded ? std::to_string(forces.size()) + " values" : std::string("a refusal")));
  }
  if (!loaded) return 0;
  if (!forces.allFinite()) fuzz::Finding("a non-finite force accepted");
  const Eigen::VectorXd again =
      ForcesFromJson(ForcesToJson(forces), static_cast<int>(forces.size()), "rt.json");
  if (!fuzz::SameBits(forces, again)) fuzz::Finding("ForcesToJson -> ForcesFromJson differs");
  return 0;
}
