// Test helpers for the JSON serialisation of options and results (formfind/json.h,
// optim/json.h, search/json.h): a field counter for plain structs and a round-trip check that
// fails when a field is added to a struct without being serialised.
#pragma once

#include <concepts>
#include <cstddef>
#include <string>
#include <utility>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace tensegrity::testing {

namespace detail {
// Converts to any member type in an unevaluated brace initialiser (the lvalue-reference form
// keeps std::optional and Eigen members from being ambiguous).
struct AnyField {
  template <typename T>
  operator T&() const;
};
template <typename T, std::size_t... I>
constexpr bool BraceInitializableWith(std::index_sequence<I...>) {
  return requires { T{(void(I), AnyField{})...}; };
}
}  // namespace detail

// Number of data members of the aggregate T (public members, no base class, no constructor):
// the largest N for which T{x1, ..., xN} compiles.
template <typename T, std::size_t N = 0>
constexpr std::size_t FieldCount() {
  if constexpr (N < 96 && detail::BraceInitializableWith<T>(std::make_index_sequence<N + 1>{})) {
    return FieldCount<T, N + 1>();
  } else {
    return N;
  }
}

// Checks that `value` survives to_json → from_json and that its JSON is complete:
// - the JSON object has one key per data member of T, less `unserialised_fields` (callbacks and
//   pointers, named by the caller), plus `derived_keys` (written only, e.g. "converged"): a field
//   added to T without a key fails here;
// - every key differs from its value in T{} (the test sets every field to a non-default value,
//   so a field that from_json does not read back cannot pass as its default);
// - reading the JSON back and writing it again gives the same JSON, and (when T has operator==)
//   a value equal to `value`.
template <typename T>
void ExpectCompleteRoundTrip(const T& value, int unserialised_fields = 0, int derived_keys = 0) {
  const nlohmann::json written = value;
  ASSERT_TRUE(written.is_object()) << written.dump();
  EXPECT_EQ(static_cast<int>(written.size()),
            static_cast<int>(FieldCount<T>()) - unserialised_fields + derived_keys)
      << "a field of the struct has no JSON key (add it to to_json/from_json), or a key was "
         "added without a field: "
      << written.dump();
  const nlohmann::json defaults = T{};
  for (const auto& [key, entry] : written.items()) {
    EXPECT_NE(entry, defaults.value(key, nlohmann::json()))
        << "key '" << key << "' is at its default; set every field to a non-default value";
  }
  const T read = written.template get<T>();
  EXPECT_EQ(nlohmann::json(read), written);
  if constexpr (std::equality_comparable<T>) {
    EXPECT_TRUE(read == value) << written.dump();
  }
}

}  // namespace tensegrity::testing
