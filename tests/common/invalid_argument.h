// The message of the std::invalid_argument a call throws, for the tests of bad input.
#pragma once

#include <exception>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

namespace tensegrity::testing {

// Runs `call` and returns the message of the std::invalid_argument it throws; "" and a test
// failure when it throws another exception or nothing.
template <typename Call>
std::string InvalidArgumentMessage(Call call) {
  try {
    call();
  } catch (const std::invalid_argument& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "threw another exception type: " << e.what();
    return "";
  }
  ADD_FAILURE() << "did not throw";
  return "";
}

}  // namespace tensegrity::testing
