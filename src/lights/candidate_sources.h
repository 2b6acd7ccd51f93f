// Candidate pdfs for RIS and ReSTIR's initial candidates. A source is prepared once per shading
// point (prepare), then draws candidate i of M: sample() returns the emitter and its pmf, the
// point on the emitter being uniform by area, so p(y) = pmf / area (area measure).
#pragma once
#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "accel/ray_tracer.h"
#include "core/params.h"
#include "estimators/resampling.h"
#include "lights/emitters.h"

namespace restir {

/// Full support: uniform or power-proportional emitter selection (`candidates.source`).
class SelectorSource {
 public:
  struct Local {};
  SelectorSource(const EmitterSet& set, EmitterSelector::Kind kind) : selector_(set, kind) {}
  /// The source named by `candidates.source` (uniform | power, default uniform).
  static SelectorSource fromParams(const EmitterSet& set, Params& p) {
    return SelectorSource(set, EmitterSelector::parse(p.getString("candidates.source", "uniform", {"uniform", "power"})));
  }
  Local prepare(const SurfacePoint&, std::vector<uint32_t>&) const { return {}; }
  uint32_t relevantCount(const Local&) const { return 0; }
  uint32_t sample(const Local&, uint32_t /*i*/, uint32_t /*M*/, float u, float& pmf) const {
    uint32_t e = selector_.sample(u);
    pmf = selector_.pmf(e);
    return e;
  }
  SupportTest support() const { return {}; }
  nlohmann::json stats() const { return nlohmann::json::object(); }
  void recordFrame(const std::vector<uint32_t>&, const std::vector<SurfacePoint>&) {}

 private:
  EmitterSelector selector_;
};

/// Influence boxes of the emitters (RESEARCH.md section 4). For emitter e of luminance L_e and
/// area A_e, the radius is r_e = sqrt(L_e A_e / (threshold * Lbar)), Lbar the mean emitter
/// luminance: the distance where the irradiance bound L_e A_e / d^2 falls to threshold * Lbar.
/// Boxes scale with the scene, and do not change when all emission is scaled.
struct InfluenceOptions {
  double threshold = 1e-2;  // `bvh.threshold` (default from the sweep in the README)
  bool clip = true;         // `bvh.clip`: cut one-sided emitters' boxes at their plane (axis-aligned normals)
  bool visibility = false;  // `bvh.boxes=visibility`: shrink each box side to the farthest ray hit
  int visRays = 64;         // `bvh.vis_rays`
};
std::vector<Box> influenceBoxes(const EmitterSet& set, const InfluenceOptions& opt, const RayTracer& tracer);

/// The poster's method: a BVH over influence boxes; candidates uniform among the emitters
/// whose box contains x (R(x)), uniform over all emitters when R(x) is empty.
/// Defensive mode draws n_uni = round(fraction * M) candidates uniformly over all emitters and
/// evaluates the mixture pmf (n_bvh p_bvh + n_uni p_uni) / M for every candidate.
class BvhSource {
 public:
  enum class Mode { Truncated, Defensive };
  struct Local {
    const uint32_t* relevant = nullptr;
    uint32_t count = 0;
    Vec3 x;
  };
  BvhSource(const EmitterSet& set, const RayTracer& tracer, const InfluenceOptions& opt, Mode mode,
            double defensiveFraction);
  Local prepare(const SurfacePoint& sp, std::vector<uint32_t>& scratch) const {
    scratch.clear();
    if (sp.valid) query_->query(sp.x, scratch);
    // Embree's traversal order may depend on how the BVH was built (thread count): sort so
    // that the candidates are a function of (seed, frame, pixel) only.
    std::sort(scratch.begin(), scratch.end());
    return {scratch.data(), uint32_t(scratch.size()), sp.x};
  }
  uint32_t relevantCount(const Local& l) const { return l.count; }
  uint32_t sample(const Local& l, uint32_t i, uint32_t M, float u, float& pmf) const {
    uint32_t e;
    if (i < uniformCount(M) || l.count == 0) e = std::min(uint32_t(u * float(n_)), n_ - 1);
    else e = l.relevant[std::min(uint32_t(u * float(l.count)), l.count - 1)];
    pmf = this->pmf(l, e, M);
    return e;
  }
  /// The (mixture) pmf of emitter e for a candidate of a pixel with state l.
  float pmf(const Local& l, uint32_t e, uint32_t M) const {
    float pBvh = l.count == 0 ? 1.0f / float(n_) : (boxes_[e].contains(l.x) ? 1.0f / float(l.count) : 0.0f);
    if (mode_ == Mode::Truncated) return pBvh;
    float nUni = float(uniformCount(M));
    return ((float(M) - nUni) * pBvh + nUni / float(n_)) / float(M);
  }
  uint32_t uniformCount(uint32_t M) const {
    if (mode_ == Mode::Truncated) return 0;
    return std::clamp(uint32_t(std::lround(fraction_ * M)), 1u, M);
  }
  SupportTest support() const { return mode_ == Mode::Truncated ? SupportTest{&boxes_} : SupportTest{}; }
  const std::vector<Box>& boxes() const { return boxes_; }
  nlohmann::json stats() const;
  /// Accumulates the influence statistics of one frame (relevant counts of valid pixels).
  void recordFrame(const std::vector<uint32_t>& relevant, const std::vector<SurfacePoint>& points);

 private:
  uint32_t n_;
  Mode mode_;
  double fraction_;
  std::vector<Box> boxes_;
  std::unique_ptr<BoxQuery> query_;
  double boxesMs_ = 0, buildMs_ = 0;
  double relevantSum_ = 0;
  uint64_t relevantMax_ = 0, pixels_ = 0, empty_ = 0;
};

}  // namespace restir
