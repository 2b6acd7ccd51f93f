// Files for the tests: the committed test data (tests/data) and fresh temporary folders.
#pragma once
#include <unistd.h>

#include <filesystem>
#include <string>

namespace restir::test {

/// tests/data/<rel> in the source tree.
inline std::string data(const std::string& rel) { return std::string(RESTIR_SOURCE_DIR) + "/tests/data/" + rel; }

/// <tmp>/restir_<suite>_<name>_<pid>, a test's own folder: removed with what it held (an
/// earlier run's), then made anew and empty unless `make` is false.
inline std::filesystem::path tempDir(const std::string& suite, const std::string& name, bool make = true) {
  namespace fs = std::filesystem;
  fs::path d = fs::temp_directory_path() / ("restir_" + suite + "_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  if (make) fs::create_directories(d);
  return d;
}

}  // namespace restir::test
