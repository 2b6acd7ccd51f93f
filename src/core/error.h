// The one error type for bad input: a message that names the file and, where there is one,
// the line or key. The CLI prints it and exits non-zero.
#pragma once
#include <stdexcept>
#include <string>

namespace restir {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Warnings go to stderr through one function so tests can capture them.
void warn(const std::string& message);

}  // namespace restir
