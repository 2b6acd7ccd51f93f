// Work counters for benchmarks: rays traced and target-function evaluations, counted per
// thread (plain thread-local data, no shared cache lines in hot loops) and summed between frames.
#pragma once
#include <cstdint>

namespace restir {

struct WorkCounters {
  uint64_t closestRays = 0;  // intersect(): primary and BRDF rays, visibility-aware box rays
  uint64_t shadowRays = 0;   // occluded()
  uint64_t targetEvals = 0;  // pHat evaluations
  WorkCounters& operator+=(const WorkCounters& o) {
    closestRays += o.closestRays;
    shadowRays += o.shadowRays;
    targetEvals += o.targetEvals;
    return *this;
  }
  /// The work done between an earlier total `o` and this one.
  WorkCounters& operator-=(const WorkCounters& o) {
    closestRays -= o.closestRays;
    shadowRays -= o.shadowRays;
    targetEvals -= o.targetEvals;
    return *this;
  }
};

namespace detail {
inline thread_local WorkCounters tlsWork;  // constant-initialised: access is one TLS load
}

/// This thread's counters (every TBB worker and the main thread are registered for summing).
inline WorkCounters& localCounters() { return detail::tlsWork; }
/// Sum over all threads so far (call when no parallel work runs).
WorkCounters totalCounters();

}  // namespace restir
