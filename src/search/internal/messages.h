// Message helpers of the search strategies' option checks. Not part of the public API.
#pragma once

#include <sstream>
#include <string>

namespace tensegrity::search_internal {

// `value` with 6 significant digits, as option messages print numbers.
inline std::string Num(double value) {
  std::ostringstream os;
  os.precision(6);
  os << value;
  return os.str();
}

// Sets *why (when not null) to `message`; returns false, for IsValid(std::string* why).
inline bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

}  // namespace tensegrity::search_internal
