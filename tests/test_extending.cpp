// docs/extending.md's worked example, built as the guide says: a candidate source written
// against the CandidateSource contract, registered under a name, and put through the tests
// every source passes (its pmf, and the unbiasedness of `ris` and unbiased `restir` with it).
// Keep this file and the guide's code the same.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "estimators/candidate_registry.h"
#include "lights/candidate_source.h"
#include "unbiased_harness.h"

using namespace restir;
using namespace restir::test;

namespace {

// --- the guide's example source (docs/extending.md, step 1) ---

/// `candidates.source=near`: an even mixture of "uniform among the emitters whose centroid is
/// within `near.distance` of x" and "uniform over all emitters" (all of it when none is near).
/// Full support: every emitter keeps at least 1/(2N).
class NearSource {
 public:
  struct Local {
    const uint32_t* near = nullptr;  // the near emitters, in increasing order
    uint32_t count = 0;
    Vec3 x;
  };
  struct Scratch {
    std::vector<uint32_t> near;
  };
  NearSource(const EmitterSet& set, float distance) : set_(set), d2_(distance * distance) {}

  Local prepare(const SurfacePoint& x, Scratch& s) const {
    s.near.clear();
    for (uint32_t e = 0; e < uint32_t(set_.size()); ++e)
      if (isNear(e, x.x)) s.near.push_back(e);
    return {s.near.data(), uint32_t(s.near.size()), x.x};
  }
  void sampleBlock(const Local& l, uint32_t /*i0*/, uint32_t /*M*/, const float* u, int n, uint32_t* emitter,
                   float* pmf) const {
    const uint32_t N = uint32_t(set_.size());
    for (int j = 0; j < n; ++j) {
      if (l.count > 0 && u[j] < 0.5f) {  // the near half, u[j] rescaled to [0, 1)
        emitter[j] = l.near[std::min(uint32_t(2.0f * u[j] * float(l.count)), l.count - 1)];
      } else {  // the uniform half (or all of it)
        const float v = l.count > 0 ? 2.0f * u[j] - 1.0f : u[j];
        emitter[j] = std::min(uint32_t(v * float(N)), N - 1);
      }
      pmf[j] = this->pmf(l, emitter[j], 0);
    }
  }
  float pmf(const Local& l, uint32_t e, uint32_t /*M*/) const {
    const float uniform = 1.0f / float(set_.size());
    if (l.count == 0) return uniform;
    return 0.5f * (isNear(e, l.x) ? 1.0f / float(l.count) : 0.0f) + 0.5f * uniform;
  }
  bool fullSupport() const { return true; }

 private:
  bool isNear(uint32_t e, Vec3 x) const {
    const Emitter& em = set_.emitters[e];
    const Vec3 d = em.p0 + (em.e1 + em.e2) * (1.0f / 3.0f) - x;
    return dot(d, d) <= d2_;
  }
  const EmitterSet& set_;
  float d2_;
};
static_assert(CandidateSource<NearSource>);

NearSource makeNearSource(const EmitterSet& set, const RayTracer&, Params& params) {
  return NearSource(set, float(params.getFloat("near.distance", 1.0, 0.0, 1e30)));
}

// --- the guide's step 2: one registry line (here at run time, as code outside src/ does) ---

void registerNear() {
  static const bool done = [] {
    registerCandidateSource({"near", "uniform near x, mixed evenly with uniform over all", restirWith<makeNearSource>});
    return true;
  }();
  (void)done;
}

}  // namespace

// --- the guide's step 3: the tests ---

TEST(Extending, NearSourcePmfMatchesItsFrequencies) {
  Scene s = loadBuiltin("mess", {{"emitters", "300"}}, 24, 14);
  EmitterSet set(s);
  const NearSource near(set, 2.0f);
  int points = 0;
  for (Vec3 x : {Vec3(0.0f, 0.5f, 0.0f), Vec3(1.5f, 0.2f, -1.0f), Vec3(50.0f, 50.0f, 50.0f)}) {
    SurfacePoint sp;
    sp.valid = true, sp.x = x, sp.n = Vec3(0, 1, 0);
    checkSourcePmf(near, set.size(), sp, 32, 400000, sidak(kAlpha, 3), 77 + uint64_t(points++));
  }
}

TEST(Extending, NearSourceIsUnbiasedInRisAndRestir) {
  registerNear();
  for (const char* name : {"cornell", "mess"}) {
    Scene s = std::string(name) == "mess" ? loadBuiltin("mess", {{"emitters", "300"}}, 24, 14)
                                          : loadBuiltin("cornell", {}, 16, 16);
    for (const UnbiasedCase& c :
         {UnbiasedCase{"ris", {"candidates.source=near", "near.distance=2"}, true},
          UnbiasedCase{"restir", {"candidates.source=near", "near.distance=2", "reuse.weights=unbiased"}, true},
          UnbiasedCase{"restir", {"candidates.source=near", "near.distance=2", "reuse.weights=pairwise"}, true}})
      testAgainstReference(s, c, 96, 3, 8192);
  }
}
