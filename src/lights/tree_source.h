// `candidates.source=tree`: candidates from the light tree (light_tree.h) at each shading point.
// Key `tree.cut` (default 32): with 0, each candidate descends the tree from the root, choosing
// children in proportion to their importance (Conty Estevez and Kulla 2018, pbrt-v4's
// BVHLightSampler), its pmf the product of its path's choices. With N > 0, prepare() refines a
// cut of N nodes of that same descent once per point (the node the descent reaches with the
// largest probability is split until N nodes), and each candidate takes a cut node by its
// probability, then an emitter of it uniformly: 2N importance evaluations a point instead of
// twice the depth a candidate. Both are exact for every emitter and unbiased.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "accel/ray_tracer.h"
#include "core/params.h"
#include "lights/candidate_source.h"
#include "lights/light_tree.h"

namespace restir {

class TreeSource {
 public:
  struct Local {
    TreeQuery q;
    const LightCut* cut = nullptr;  // null: descent per candidate
  };
  struct Scratch {
    LightCut cut;
    LightCut::Heap heap;
  };
  /// How update() follows moving emitters (`tree.update`): a new tree, or the refit of this one.
  enum class Update { Rebuild, Refit };
  TreeSource(const EmitterSet& set, int cut, Update update = Update::Refit)
      : set_(&set), tree_(set), cutSize_(cut), update_(update) {}
  /// The emitters moved (Restir::sceneChanged).
  void update() {
    if (update_ == Update::Refit)
      tree_.refit(*set_);
    else
      tree_ = LightTree(*set_);
  }

  Local prepare(const SurfacePoint& sp, Scratch& s) const {
    Local l{{sp.x, sp.n}, nullptr};
    if (cutSize_ > 0) {
      tree_.buildCut(l.q, cutSize_, s.cut, s.heap);
      l.cut = &s.cut;
    }
    return l;
  }
  /// sampleBlockWords from the contract's 24-bit numbers (the candidate loop gives words).
  void sampleBlock(const Local& l, uint32_t i0, uint32_t M, const float* u, int n, uint32_t* emitter,
                   float* pmf) const {
    uint64_t words[64];
    wordsOfUniforms(u, n, words);
    sampleBlockWords(l, i0, M, words, n, emitter, pmf);
  }
  void sampleBlockWords(const Local& l, uint32_t, uint32_t, const uint64_t* words, int n, uint32_t* emitter,
                        float* pmf) const {
    for (int j = 0; j < n; ++j)
      emitter[j] = l.cut ? tree_.sampleCut(*l.cut, words[j], pmf[j]) : tree_.descend(l.q, words[j], pmf[j]);
  }
  float pmf(const Local& l, uint32_t e, uint32_t) const {
    return l.cut ? tree_.cutPmf(*l.cut, e) : tree_.descentPmf(l.q, e);
  }
  /// Every emitter that can light the point has a positive pmf (light_tree.h).
  bool fullSupport() const { return true; }
  bool reaches(const Local& l, uint32_t e, uint32_t M) const {
    return l.cut ? pmf(l, e, M) > 0 : tree_.descentReaches(l.q, e);
  }
  nlohmann::json stats(std::span<const Scratch* const>) const {
    return {{"tree_build_ms", tree_.buildMs()},
            {"tree_nodes", tree_.nodes().size()},
            {"tree_depth", tree_.depth()}};  // build or last update
  }
  const LightTree& tree() const { return tree_; }

 private:
  const EmitterSet* set_;
  LightTree tree_;
  int cutSize_;
  Update update_;
};
static_assert(CandidateSource<TreeSource>);

/// The source `candidates.source=tree` names, from its keys.
inline TreeSource makeTreeSource(const EmitterSet& set, const RayTracer&, Params& params) {
  const int cut = int(params.getInt("tree.cut", 32, 0, 4096));
  // tree.update: read where emitters move (or where given: a key nothing reads is an error).
  const bool refit = set.animationOf.empty() && !params.has("tree.update")
                         ? true
                         : params.getString("tree.update", "refit", {"rebuild", "refit"}) == "refit";
  return TreeSource(set, cut, refit ? TreeSource::Update::Refit : TreeSource::Update::Rebuild);
}

}  // namespace restir
