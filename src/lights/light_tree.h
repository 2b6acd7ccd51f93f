// A light BVH with importance (Conty Estevez and Kulla 2018; the design of pbrt-v4's
// BVHLightSampler), shared by the `tree` and `grid` candidate sources. Each node bounds its
// emitters by a box, a cone of normals and their total power. A query (a shading point, or a
// region of space with a cone of normals) weighs a node by an importance that bounds what the
// node's emitters can send there; a descent chooses children in proportion to it, so the pmf of
// an emitter is the product of the choices on its path.
//
// Unbiasedness rests on one property: a node's importance is zero only where none of its
// emitters can light any point of the query with any of its normals: every direction from the
// node's bounds to the query lies outside the emitters' emission (behind every one-sided
// emitter), or every direction from the query into the bounds lies below its horizon. Where
// neither child of a node can, the choice goes by power, so the pmfs always sum to one.
#pragma once
#include <algorithm>
#include <cstdint>
#include <vector>

#include "lights/emitters.h"

namespace restir {

/// A node of the light tree. Its leaves' emitters are, in leaf order (depth first), positions
/// firstLeaf .. firstLeaf + leafCount - 1.
struct alignas(64) LightTreeNode {
  Vec3 lo, hi;             // bounds of the emitters
  Vec3 w;                  // cone axis of the emitters' normals
  float cosO = 1;          // cos theta_o: every emitter normal within theta_o of w
  float phi = 0;           // total emitted power
  uint32_t second = 0;     // interior: index of the second child (the first is this + 1); leaf: the emitter
  uint32_t parent = 0;     // UINT32_MAX at the root
  uint32_t firstLeaf = 0;  // leaf-order position of the first emitter below
  uint32_t leafCount = 0;  // emitters below
  uint32_t flags = 0;      // kLeaf, kTwoSided
  static constexpr uint32_t kLeaf = 1, kTwoSided = 2;
  bool leaf() const { return flags & kLeaf; }
};
static_assert(sizeof(LightTreeNode) == 64);

/// Where importance is evaluated: every point within `radius` of x, with every normal within
/// the cone of axis n and cosine cosN (a shading point: radius 0, cosN 1).
struct TreeQuery {
  Vec3 x, n;
  float radius = 0;
  float cosN = 1;
};

/// A node's importance for a query: phi cos(theta') cos(theta_i') / d^2, theta' the least angle
/// between an emitter normal and a direction to the query, theta_i' the least angle between a
/// query normal and a direction into the bounds, d clamped below by the bounds' radius.
float lightTreeImportance(const LightTreeNode& node, const TreeQuery& q);

/// A cut of the tree for one query: nodes whose leaf ranges are disjoint, with the probability
/// P of the descent reaching each (sorted by firstLeaf; nodes with P = 0 left out), cdf their
/// running sum. Its emitter pmf: P of the emitter's node over the node's emitter count (uniform
/// inside a node: by power would cost a search per candidate).
struct LightCut {
  struct Entry {
    uint32_t firstLeaf, leafCount, node;
    float P, cdf;
    float importance;  // lightTreeImportance of the node for the cut's query
  };
  std::vector<Entry> entries;  // kept between cuts: no allocation once grown
  /// The entries' firstLeaf alone, in their order (cutEntryOf's search reads only these).
  std::vector<uint32_t> first;
  void clear() { entries.clear(), first.clear(); }
  /// A node still to split while a cut is built, ordered by (P, node).
  struct Pending {
    float P;
    uint32_t node;
    float importance;  // negative: not evaluated yet (the root)
    bool operator<(const Pending& o) const { return P < o.P || (P == o.P && node < o.node); }
  };
  using Heap = std::vector<Pending>;
};

class LightTree {
 public:
  explicit LightTree(const EmitterSet& set);
  /// The same tree over the emitters' new places (moving lights): every node's bounds, cone and
  /// power anew from its leaves up, the topology kept. The bounds stay exact unions, so the
  /// importance keeps its zero-only-where-no-light property; only the split quality can age.
  /// buildMs() then gives the refit's time.
  void refit(const EmitterSet& set);
  const std::vector<LightTreeNode>& nodes() const { return nodes_; }
  size_t emitters() const { return leafOf_.size(); }
  double buildMs() const { return buildMs_; }
  uint32_t depth() const { return depth_; }
  /// The leaf node of emitter e.
  uint32_t leafOf(uint32_t e) const { return leafOf_[e]; }

  /// The probabilities of node's two children for q (in proportion to importance, or power).
  void childProbabilities(uint32_t node, const TreeQuery& q, float& p0, float& p1) const {
    float i0, i1;
    childProbabilities(node, q, p0, p1, i0, i1);
  }
  /// The same, with the children's importances (before the fallbacks to power) in i0, i1.
  void childProbabilities(uint32_t node, const TreeQuery& q, float& p0, float& p1, float& i0, float& i1) const;

  /// Stochastic descent from the root for q with 64 random bits: the emitter and its pmf. The
  /// descent rescales a 53-bit uniform number level by level and takes fresh bits from the
  /// word's hash once 40 bits are used.
  uint32_t descend(const TreeQuery& q, uint64_t word, float& pmf) const;
  /// descend()'s pmf of emitter e (its path's choices, multiplied top-down as descend does).
  float descentPmf(const TreeQuery& q, uint32_t e) const;
  /// descentPmf(q, e) > 0, testing the nodes on e's path (their siblings only where needed).
  bool descentReaches(const TreeQuery& q, uint32_t e) const;

  /// The cut of at most `size` nodes that greedy refinement of the descent's distribution
  /// reaches: the node of largest P is split until the cut has `size` nodes or only leaves.
  /// `heap` is working memory.
  void buildCut(const TreeQuery& q, int size, LightCut& cut, LightCut::Heap& heap) const;
  /// An emitter from a cut with 64 random bits (32 for the node, 32 for the emitter in it).
  uint32_t sampleCut(const LightCut& cut, uint64_t word, float& pmf) const;
  float cutPmf(const LightCut& cut, uint32_t e) const;
  /// The index of the cut entry whose node holds emitter e (-1: none).
  int cutEntryOf(const LightCut& cut, uint32_t e) const;
  /// Cuts of at most this many nodes are searched by a count, larger ones by bisection.
  static constexpr size_t kLinearCut = 64;
  /// An emitter of cut entry c's node, uniformly, from the low 32 bits of word.
  uint32_t emitterInNode(const LightCut::Entry& c, uint64_t word) const {
    const uint32_t k = std::min(uint32_t(double(uint32_t(word)) * 0x1p-32 * c.leafCount), c.leafCount - 1);
    return leafEmitter_[c.firstLeaf + k];
  }

 private:
  std::vector<LightTreeNode> nodes_;
  std::vector<uint32_t> leafOf_;       // emitter -> its leaf node
  std::vector<uint32_t> leafPos_;      // emitter -> its leaf-order position
  std::vector<uint32_t> leafEmitter_;  // leaf-order position -> emitter
  double buildMs_ = 0;
  uint32_t depth_ = 0;
};

}  // namespace restir
