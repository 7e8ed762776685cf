// Internal (not part of the public API): the one number formatter of the toolkit's messages and
// the field checks behind every IsValid ("rod_length = -0.3 m; must be finite and > 0").
#pragma once

#include <cmath>
#include <sstream>
#include <string>

namespace tensegrity::internal {

// A double for messages: up to 10 significant digits, the shortest form ("0.341", "1e-09",
// "nan", "inf").
inline std::string FormatNumber(double value) {
  std::ostringstream os;
  os.precision(10);
  os << value;
  return os.str();
}

// A double for messages with `significant_digits` significant digits (as printf's %g: "0.341",
// "1e-09", "nan", "inf").
inline std::string FormatNumber(double value, int significant_digits) {
  std::ostringstream os;
  os.precision(significant_digits);
  os << value;
  return os.str();
}

// Sets *why (when not null) to `message` and returns false: the failure branch of an
// IsValid(std::string* why).
inline bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

// Checks fields in order and keeps the first failure as "<name> = <value>[ <unit>]; must be
// <rule>". Usage, in an IsValid:
//   return internal::FieldChecks()
//       .Positive("rod_length", rod_length, "m")
//       .NonNegative("stiffness", stiffness, "N/m")
//       .Passed(why);
class FieldChecks {
 public:
  // finite and > 0.
  FieldChecks& Positive(const std::string& name, double value, const std::string& unit = "") {
    return Check(std::isfinite(value) && value > 0, name, value, unit, "finite and > 0");
  }
  // finite and >= 0.
  FieldChecks& NonNegative(const std::string& name, double value, const std::string& unit = "") {
    return Check(std::isfinite(value) && value >= 0, name, value, unit, "finite and >= 0");
  }
  // finite.
  FieldChecks& Finite(const std::string& name, double value, const std::string& unit = "") {
    return Check(std::isfinite(value), name, value, unit, "finite");
  }
  // An integer >= minimum.
  FieldChecks& AtLeast(const std::string& name, long long value, long long minimum) {
    if (message_.empty() && !(value >= minimum)) {
      message_ = name + " = " + std::to_string(value) + "; must be >= " + std::to_string(minimum);
    }
    return *this;
  }
  // Any condition, with its rule ("in (0, 1]").
  FieldChecks& Check(bool ok, const std::string& name, double value, const std::string& unit,
                     const std::string& rule) {
    if (message_.empty() && !ok) {
      message_ = name + " = " + FormatNumber(value) + (unit.empty() ? "" : " " + unit) + "; must be " + rule;
    }
    return *this;
  }

  // True when every check passed; otherwise false and, if `why` is not null, the first failure.
  bool Passed(std::string* why) const {
    if (message_.empty()) return true;
    if (why != nullptr) *why = message_;
    return false;
  }
  // The first failure, or "" when every check passed.
  const std::string& message() const { return message_; }

 private:
  std::string message_;
};

}  // namespace tensegrity::internal
