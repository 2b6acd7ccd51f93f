// Tests of the SIMD kernels run once per target of the machine (simd/targets.h), `scalar`
// included, so that every target is checked against the same scalar reference.
#pragma once
#include <gtest/gtest.h>

#include <string>

#include "simd/targets.h"

namespace restir {

/// body(target) with each available SIMD target pinned in turn; the best target afterwards.
template <class F>
void forEachSimdTarget(F body) {
  struct Restore {
    ~Restore() { simd::pin("best"); }
  } restore;
  for (const std::string& t : simd::availableTargets()) {
    SCOPED_TRACE("SIMD target " + t);
    simd::pin(t);
    body(t);
  }
}

}  // namespace restir
