// Work counters for benchmarks: rays traced and target-function evaluations, counted per
// thread (no shared cache lines in hot loops) and summed between frames.
#pragma once
#include <cstdint>

namespace restir {

struct WorkCounters {
  uint64_t closestRays = 0;   // intersect(): primary and BRDF rays, visibility-aware box rays
  uint64_t shadowRays = 0;    // occluded()
  uint64_t targetEvals = 0;   // pHat evaluations
  WorkCounters& operator+=(const WorkCounters& o) {
    closestRays += o.closestRays;
    shadowRays += o.shadowRays;
    targetEvals += o.targetEvals;
    return *this;
  }
};

/// This thread's counters.
WorkCounters& localCounters();
/// Sum over all threads so far (call when no parallel work runs).
WorkCounters totalCounters();

}  // namespace restir
