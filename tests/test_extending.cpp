// docs/extending.md's worked example, built as the guide says: a candidate source written
// against the CandidateSource contract, registered under a name, and put through the tests
// every source passes (its pmf, and the unbiasedness of `ris` and unbiased `restir` with it).
// Keep this file and the guide's code the same.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "core/sampling.h"
#include "estimators/candidate_registry.h"
#include "lights/candidate_source.h"
#include "unbiased_harness.h"

using namespace restir;
using namespace restir::test;

namespace {

// --- the guide's example source (docs/extending.md, step 1) ---

/// `candidates.source=near`: an even mixture of "uniform among the emitters whose centroid is
/// within `near.distance` of x" and "uniform over all emitters" (all of it when none is near):
/// candidate i is uniform for even i, near for odd i. Full support: every emitter keeps at
/// least half its uniform pmf (ceil(M/2) of the M candidates are uniform). The uniform draws use UniformIndex and
/// ListIndex (core/sampling.h), whose pmfs are exact under the sampler's 2^24 numbers (1/N is not).
class NearSource {
 public:
  struct Local {
    const uint32_t* near = nullptr;  // the near emitters, in increasing order
    uint32_t count = 0;
    ListIndex index;  // uniform draws from the near list (count > 0)
    Vec3 x;
  };
  struct Scratch {
    std::vector<uint32_t> near;
  };
  NearSource(const EmitterSet& set, float distance)
      : set_(set), all_(set, EmitterSelector::Kind::Uniform), d2_(distance * distance) {}

  Local prepare(const SurfacePoint& x, Scratch& s) const {
    s.near.clear();
    for (uint32_t e = 0; e < uint32_t(set_.size()); ++e)
      if (isNear(e, x.x)) s.near.push_back(e);
    Local l{s.near.data(), uint32_t(s.near.size()), {}, x.x};
    if (l.count > 0) l.index = ListIndex(l.count);
    return l;
  }
  void sampleBlock(const Local& l, uint32_t i0, uint32_t M, const float* u, int n, uint32_t* emitter,
                   float* pmf) const {
    for (int j = 0; j < n; ++j) {
      const bool near = l.count > 0 && (i0 + uint32_t(j)) % 2 == 1;
      emitter[j] = near ? l.near[l.index.sample(u[j])] : all_.sample(u[j]);
      pmf[j] = this->pmf(l, emitter[j], M);
    }
  }
  /// The mixture over the M candidates: floor(M/2) near draws and ceil(M/2) uniform ones.
  float pmf(const Local& l, uint32_t e, uint32_t M) const {
    const float uniform = all_.pmf(e);
    if (l.count == 0) return uniform;
    const uint32_t* at = std::lower_bound(l.near, l.near + l.count, e);
    const float pNear = at != l.near + l.count && *at == e ? l.index.pmf(uint32_t(at - l.near)) : 0.0f;
    const float nNear = float(M / 2);
    return (nNear * pNear + (float(M) - nNear) * uniform) / float(M);
  }
  bool fullSupport() const { return true; }

 private:
  bool isNear(uint32_t e, Vec3 x) const {
    const Emitter& em = set_.emitters[e];
    const Vec3 d = em.p0 + (em.e1 + em.e2) * (1.0f / 3.0f) - x;
    return dot(d, d) <= d2_;
  }
  const EmitterSet& set_;
  EmitterSelector all_;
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
