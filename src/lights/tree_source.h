// `candidates.source=tree`: a light BVH with importance sampling (Conty Estevez and Kulla 2018;
// the design of pbrt-v4's BVHLightSampler). Each node bounds its emitters by a box, a cone of
// normals and their total power; a candidate descends from the root, choosing a child in
// proportion to an importance that bounds what the child's emitters can send to the shading
// point. The pmf of an emitter is the product of the choices on its path, so it is exact for
// any emitter (pmf() walks the path up from the emitter's leaf).
//
// Unbiased: a node's importance is zero only where none of its emitters can light the point:
// every direction from the node's bounds to the point lies outside the emitters' emission
// (behind every one-sided emitter), or every direction from the point into the bounds lies
// below the point's horizon. Keys (makeTreeSource): none yet; the build is the surface area
// orientation heuristic with 12 buckets per axis.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "accel/ray_tracer.h"
#include "core/params.h"
#include "lights/candidate_source.h"
#include "lights/emitters.h"

namespace restir {

/// A node of the light tree: its emitters' bounds, normals' cone and power. 64 bytes.
struct alignas(64) LightTreeNode {
  Vec3 lo, hi;       // bounds of the emitters
  Vec3 w;            // cone axis of the emitters' normals
  float cosO = 1;    // cos theta_o: every emitter normal within theta_o of w
  float phi = 0;     // total emitted power
  uint32_t second;   // interior: index of the second child (the first is this + 1); leaf: the emitter
  uint32_t parent;   // UINT32_MAX at the root
  uint32_t flags;    // kLeaf, kTwoSided
  static constexpr uint32_t kLeaf = 1, kTwoSided = 2;
  bool leaf() const { return flags & kLeaf; }
};
static_assert(sizeof(LightTreeNode) == 64);

/// A node's importance at shading point x with normal n (unit): phi cos(theta') cos(theta_i') /
/// max(d^2, r^2), with theta' the least angle between an emitter normal and a direction to x, and
/// theta_i' the least angle between n and a direction into the node's bounds (pbrt-v4's form).
/// Zero exactly where the node's emitters provably cannot light x (see the file comment).
float lightTreeImportance(const LightTreeNode& node, Vec3 x, Vec3 n);

class TreeSource {
 public:
  struct Local {
    Vec3 x, n;
  };
  struct Scratch {};
  explicit TreeSource(const EmitterSet& set);

  Local prepare(const SurfacePoint& sp, Scratch&) const { return {sp.x, sp.n}; }
  /// Draws with 24-bit uniform numbers (the contract's form); the candidate loop uses
  /// sampleBlockWords, 64 random bits per candidate.
  void sampleBlock(const Local& l, uint32_t i0, uint32_t M, const float* u, int n, uint32_t* emitter,
                   float* pmf) const;
  /// Candidates from 64-bit random words: the descent rescales a 53-bit uniform number level by
  /// level and takes fresh bits from the word's hash once 40 bits are used. Where neither child
  /// of a node can light x, the choice goes by power, so the pmfs always sum to one.
  void sampleBlockWords(const Local& l, uint32_t i0, uint32_t M, const uint64_t* words, int n, uint32_t* emitter,
                        float* pmf) const;
  float pmf(const Local& l, uint32_t e, uint32_t M) const;
  /// pmf(l, e, M) > 0, testing only the nodes on e's path.
  bool reaches(const Local& l, uint32_t e, uint32_t M) const;
  nlohmann::json stats(std::span<const Scratch* const>) const;

  const std::vector<LightTreeNode>& nodes() const { return nodes_; }

 private:
  uint32_t descend(Vec3 x, Vec3 n, uint64_t word, float& pmf) const;
  std::vector<LightTreeNode> nodes_;
  std::vector<uint32_t> leafOf_;  // emitter -> its leaf node
  double buildMs_ = 0;
  uint32_t depth_ = 0;
};
static_assert(CandidateSource<TreeSource>);

/// The source `candidates.source=tree` names.
TreeSource makeTreeSource(const EmitterSet& set, const RayTracer& tracer, Params& params);

}  // namespace restir
