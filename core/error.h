#pragma once

#include <stdexcept>
#include <string>

namespace alper {

// The one exception type of the project. Thrown for contract violations and
// bad input; the message names the file, the key or the value and what was
// expected. Expected algorithmic failures (too few rocks, flat score map) are
// reported in result structs, never thrown.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace alper
