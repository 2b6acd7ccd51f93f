// Full-support candidate sources: `candidates.source=uniform` (every emitter 1/N, the paper's
// choice) and `candidates.source=power` (proportional to emitted power, an alias table).
#pragma once
#include <cstdint>

#include "lights/candidate_source.h"
#include "lights/emitters.h"

namespace restir {

/// Candidates from one EmitterSelector, the same pmf at every point and for every candidate.
class SelectorSource {
 public:
  struct Local {};
  struct Scratch {};
  SelectorSource(const EmitterSet& set, EmitterSelector::Kind kind) : selector_(set, kind) {
    for (uint32_t e = 0; e < uint32_t(set.size()); ++e) full_ &= selector_.pmf(e) > 0;
  }
  Local prepare(const SurfacePoint&, Scratch&) const { return {}; }
  void sampleBlock(const Local&, uint32_t /*i0*/, uint32_t /*M*/, const float* u, int n, uint32_t* emitter,
                   float* pmf) const {
    selector_.sampleBlock(u, n, emitter, pmf);
  }
  float pmf(const Local&, uint32_t e, uint32_t /*M*/) const { return selector_.pmf(e); }
  /// Uniform always; power unless an emitter has no power.
  bool fullSupport() const { return full_; }

 private:
  EmitterSelector selector_;
  bool full_ = true;
};
static_assert(CandidateSource<SelectorSource>);

}  // namespace restir
