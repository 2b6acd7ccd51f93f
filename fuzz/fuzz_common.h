// Shared by the libFuzzer targets (fuzz_*.cpp): a private scratch directory holding a copy of
// tests/data/loaders/ (so that includes, material libraries and textures named by an input can
// resolve), file writing, and the rule for what counts as a finding.
//
// Expected: the loader returns a scene, or throws restir::InputError. Also tolerated:
// std::bad_alloc (the input asks for more memory than the fuzzer's -rss_limit_mb / malloc limit).
// A finding: any other exception (it escapes and libFuzzer reports "deadly signal" via abort),
// a crash, an ASan/UBSan report, or a timeout.
#pragma once
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <new>
#include <string>

#include "core/error.h"
#include "core/params.h"
#include "scene/scene.h"

namespace restir::fuzz {

namespace fs = std::filesystem;

inline const fs::path& scratchDir() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("restir_fuzz_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    std::error_code ec;
    fs::copy(fs::path(RESTIR_SOURCE_DIR) / "tests/data/loaders", d, fs::copy_options::recursive, ec);
    // Remove the directory at exit (libFuzzer exits through exit() after -max_total_time).
    std::atexit([] {
      std::error_code e;
      fs::remove_all(fs::temp_directory_path() / ("restir_fuzz_" + std::to_string(::getpid())), e);
    });
    return d;
  }();
  return dir;
}

inline std::string writeFile(const std::string& name, const uint8_t* data, size_t size) {
  fs::path p = scratchDir() / name;
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  out.close();
  return p.string();
}

inline void removeFile(const std::string& name) {
  std::error_code ec;
  fs::remove(scratchDir() / name, ec);
}

/// Runs `load` and classifies the outcome; anything unexpected aborts (a libFuzzer finding).
template <class F>
void expectSceneOrInputError(const char* what, F&& load) {
  try {
    Scene s = load();
    (void)s.contentHash();  // touch everything the loader produced
  } catch (const InputError&) {
    // expected for bad input
  } catch (const std::bad_alloc&) {
    // tolerated: the input asked for too much memory
  } catch (const std::exception& e) {
    std::fprintf(stderr, "FINDING (%s): exception other than InputError: %s\n", what, e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "FINDING (%s): non-std exception\n", what);
    std::abort();
  }
}

}  // namespace restir::fuzz
