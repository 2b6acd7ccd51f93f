#include "simd/targets.h"

#include <hwy/highway.h>
#include <hwy/targets.h>

#include <atomic>
#include <cctype>
#include <cstdlib>

#include "core/error.h"

namespace restir::simd {

namespace {
std::atomic<bool> gScalar{false};

/// This project's name of a Highway target: lower case, AVX3 called avx512.
std::string nameOf(int64_t target) {
  if (target == HWY_AVX3) return "avx512";
  if (target == HWY_AVX3_DL) return "avx512-dl";
  std::string s = hwy::TargetName(target);
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// The Highway targets the CPU supports and the kernels were compiled for, best first: what the
/// machine has (listed on the first call, before pin() can have masked any).
const std::vector<int64_t>& machineTargets() {
  static const std::vector<int64_t> list = [] {
    std::vector<int64_t> out;
    for (int64_t t = hwy::SupportedTargets() & HWY_TARGETS; t != 0; t &= t - 1) out.push_back(t & ~(t - 1));
    return out;
  }();
  return list;
}

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}
}  // namespace

std::vector<std::string> availableTargets() {
  std::vector<std::string> names;
  for (int64_t t : machineTargets()) names.push_back(nameOf(t));
  names.push_back("scalar");
  return names;
}

std::string currentTarget() {
  if (gScalar) return "scalar";
  const int64_t t = hwy::SupportedTargets() & HWY_TARGETS;
  return t == 0 ? "scalar" : nameOf(t & ~(t - 1));
}

void pin(const std::string& name) {
  const std::vector<int64_t>& targets = machineTargets();
  if (name == "scalar") {
    gScalar = true;
    return;
  }
  for (int64_t t : targets)
    if (name == nameOf(t) || (name == "best" && t == targets.front())) {
      gScalar = false;
      hwy::SetSupportedTargetsForTest(t);
      hwy::GetChosenTarget().Update(hwy::SupportedTargets());
      return;
    }
  throw InputError("RESTIR_SIMD=" + name + ": not a SIMD target of this machine (available: best, " +
                   joined(availableTargets()) + ")");
}

void pinFromEnvironment() {
  const char* v = std::getenv("RESTIR_SIMD");
  if (v && *v) pin(v);
}

bool scalarPinned() { return gScalar.load(std::memory_order_relaxed); }

}  // namespace restir::simd
