// Test-name suffixes for suites parameterised by a registry name ("nlopt:LD_SLSQP").
#pragma once

#include <cctype>
#include <string>

#include <gtest/gtest.h>

namespace tensegrity::testing {

// The parameter with every character that is not a letter or digit replaced by '_'
// (GoogleTest accepts only those in test names).
inline std::string ParamName(const ::testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  for (char& c : name) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return name;
}

}  // namespace tensegrity::testing
