// ReSTIR (Bitterli et al. 2020) over any candidate source, in GRIS form (Lin et al. 2022):
//   1. candidates: RIS over M candidates from the source pdf p:  w_i = pHat(x_i) / (M p(x_i)),
//      W = sum w_i / pHat(y)                                        [Bitterli eq. 6, Alg. 3]
//   2. temporal: combine with the previous frame's reservoir at the reprojected pixel, its M
//      capped at `reuse.cap` x the current M; rejected by depth and normal similarity.
//   3. spatial: combine with k neighbours in a disc of `reuse.radius` pixels (same tests),
//      reading one buffer and writing another; the centre reservoir is always included.
//      `reuse.passes` > 1 repeats it on the last pass's reservoirs [Bitterli sec. 4, Alg. 5];
//      with `reuse.passes_share` only at the pixels whose candidates come mostly from the
//      source's full-support technique (a function of x: each pixel's estimate stays unbiased).
//   4. shading: L = f_r L_e G V(x, y) W, one shadow ray.
// With reuse disabled this is plain RIS (`ris`). `reuse.weights=biased|unbiased|pairwise`
// selects 1/M, generalized balance heuristic or pairwise MIS weights (reuse_weights.h). The
// candidates' reservoirs and the combinations (biased, and pairwise or balance weights on a
// full-support source) run the 16 pixels of a 4 x 4 block side by side, one lane each
// (`reuse.lanes`, the same image); temporal reuse in lanes then runs inside the candidate pass,
// on each 4 x 4 block as its reservoirs are made (the stage split still reports its time as
// `temporal`).
// BSDF candidates (`candidates.bsdf`) weigh every candidate by the balance heuristic over both
// techniques with the BSDF density unshadowed, which is exact for the pixel's own estimate (an
// occluded emitter contributes nothing there) but leaves a reservoir short of the occluded
// emitters that a neighbour, or the same pixel a frame later, may see. Under reuse, two ways
// out (`candidates.bsdf_reuse`): `shared` (the default) puts visibility into the density where
// the BSDF's share of the balance heuristic is large and leaves the BSDF technique out where it
// is small (sharedWeights), so the one reservoir is unbiased for every pixel that reuses it;
// `own` keeps the BSDF candidates the pixel's own (a full-support source): its neighbours reuse
// its light-only reservoir (current_), and so does the next frame (the history is current_ after
// temporal reuse, before spatial); the pixel's own estimate combines its reservoir with its BSDF
// candidates (own_, which takes the same history) with its neighbours' light-only ones.
#pragma once
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <optional>

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/large_array.h"
#include "core/params.h"
#include "core/prefetch.h"
#include "core/sampling.h"
#include "core/transpose.h"
#include "estimators/bsdf_bound.h"
#include "estimators/resampling.h"
#include "estimators/reuse_weights.h"
#include "lights/candidate_source.h"
#include "render/frame_loop.h"
#include "render/parallel.h"
#include "simd/kernels.h"

namespace restir {

/// The most BSDF candidates a pixel draws (`candidates.bsdf`).
inline constexpr uint32_t kMaxBsdf = 64;

struct RestirOptions {
  uint32_t M = 32;       // `candidates.count`
  uint32_t bsdf = 0;     // `candidates.bsdf`: BSDF-sampled candidates per pixel (N)
  float bsdfNear = 0;    // `candidates.bsdf_near`: kappa > 0, N only near an emitter (else everywhere)
  uint32_t bsdfFar = 0;  // `candidates.bsdf_far`: with bsdf_near, the BSDF candidates elsewhere (<= N)
  /// `candidates.bsdf_rays`: what a BSDF ray hits first: the scene's closest surface (`scene`),
  /// the closest emitter (`emitters`, occluders ignored), or the closest emitter and then a
  /// shadow ray to it (`emitters-visible`: the candidates of `scene`, for cheaper rays).
  enum class BsdfRays { Scene, Emitters, EmittersVisible } bsdfRays = BsdfRays::EmittersVisible;
  /// `candidates.bsdf_reuse`: under reuse, a pixel's BSDF candidates go into the one reservoir
  /// that its neighbours and the next frame reuse (`shared`), with visibility-aware weights
  /// (sharedWeights) that keep it unbiased, or stay its own (`own`: a second reservoir; on a
  /// source without full support they are shared without those weights, with a small bias).
  enum class BsdfReuse { Own, Shared } bsdfReuse = BsdfReuse::Shared;
  /// `candidates.bsdf_cutoff`: `shared` weights: the BSDF technique's balance share above which
  /// a light candidate's weight counts its visibility, and below which a BSDF candidate's
  /// weight is zero.
  float bsdfCutoff = 0.1f;
  /// `candidates.bsdf_bound`: with `shared` weights and a cutoff, skip a point's BSDF rays where
  /// no candidate of any emitter can pass the cutoff (bsdfMayCount; the same image).
  bool bsdfBound = true;
  /// `candidates.stratify`: stratified candidates: the source's (where it stratifies, the bvh
  /// source: each technique's run of candidates over the strata of its uniform numbers) and
  /// the BSDF candidates' directions (a pixel's N over an a x b grid of strata, a b = N).
  bool stratify = false;
  bool temporal = true;       // `reuse.temporal`
  bool spatial = true;        // `reuse.spatial`
  int k = 8;                  // `reuse.k`
  int passes = 1;             // `reuse.passes`: spatial reuse passes, each over the last one's reservoirs
  float passesShare = 0;      // `reuse.passes_share`: the passes after the first where the fallback share is this high
  float radius = 5;           // `reuse.radius` (pixels)
  float cap = 20;             // `reuse.cap`: previous M <= cap * M
  float normalCos = 0.9063f;  // cos of `reuse.normal_deg` (25 degrees, Bitterli et al.)
  float depthRel = 0.1f;      // `reuse.depth`: relative depth difference
  CombineOptions combine;     // `reuse.weights`, `reuse.visibility`
  bool lanes = true;          // `reuse.lanes`: 4 x 4 blocks side by side, one lane a pixel (same image)

  /// Reads the keys; `withReuse` false (RIS) reads only candidates.count.
  static RestirOptions read(Params& p, bool withReuse) {
    RestirOptions o;
    o.M = uint32_t(p.getInt("candidates.count", 32, 1, 4096));
    o.bsdf = uint32_t(p.getInt("candidates.bsdf", 0, 0, kMaxBsdf));
    o.bsdfNear = float(p.getFloat("candidates.bsdf_near", 0.0, 0.0, 1e6));
    o.bsdfFar = uint32_t(p.getInt("candidates.bsdf_far", 0, 0, kMaxBsdf));
    if (o.bsdfFar > 0 && (o.bsdfNear <= 0 || o.bsdfFar > o.bsdf))
      throw InputError("candidates.bsdf_far=" + std::to_string(o.bsdfFar) +
                       " needs candidates.bsdf_near > 0 and at most candidates.bsdf (" + std::to_string(o.bsdf) +
                       ") BSDF candidates");
    const std::string rays =
        p.getString("candidates.bsdf_rays", "emitters-visible", {"scene", "emitters", "emitters-visible"});
    o.bsdfRays = rays == "scene"      ? BsdfRays::Scene
                 : rays == "emitters" ? BsdfRays::Emitters
                                      : BsdfRays::EmittersVisible;
    o.stratify = p.getBool("candidates.stratify", false);
    if (!withReuse) {
      o.temporal = o.spatial = false;
      return o;
    }
    o.bsdfReuse = p.getString("candidates.bsdf_reuse", "shared", {"shared", "own"}) == "shared" ? BsdfReuse::Shared
                                                                                                : BsdfReuse::Own;
    o.bsdfCutoff = float(p.getFloat("candidates.bsdf_cutoff", 0.1, 0.0, 1.0));
    o.bsdfBound = p.getBool("candidates.bsdf_bound", true);
    o.temporal = p.getBool("reuse.temporal", true);
    o.spatial = p.getBool("reuse.spatial", true);
    o.k = int(p.getInt("reuse.k", 8, 0, 64));
    o.passes = int(p.getInt("reuse.passes", 1, 1, 8));  // spatialPassSlot: below 16
    o.passesShare = float(p.getFloat("reuse.passes_share", 0.0, 0.0, 1.0));
    o.radius = float(p.getFloat("reuse.radius", 5.0, 0.0, 1000.0));
    o.cap = float(p.getFloat("reuse.cap", 20.0, 0.0, 1e6));
    o.normalCos = float(std::cos(p.getFloat("reuse.normal_deg", 25.0, 0.0, 180.0) * kPi / 180.0));
    o.depthRel = float(p.getFloat("reuse.depth", 0.1, 0.0, 1e6));
    std::vector<std::string> weights;
    for (const ReuseWeight& w : reuseWeights()) weights.push_back(w.name);
    o.combine.weights = &reuseWeight(p.getString("reuse.weights", weights.front(), weights));
    o.combine.visibility = p.getBool("reuse.visibility", false);
    o.lanes = p.getBool("reuse.lanes", true);
    return o;
  }
};

/// Neighbour similarity (Bitterli et al. 2020, section 6): normals within the angle, depths
/// within the relative difference (nA: the receiver's normal; depthA: its depth as the
/// neighbour's camera would see it). Fails for a neighbour without a surface (its key's depth
/// is NaN).
inline bool similar(Vec3 nA, const NeighbourKey& b, float depthA, const RestirOptions& o) {
  const bool normal = dot(nA, b.n) >= o.normalCos, depth = std::fabs(depthA - b.depth) <= o.depthRel * depthA;
  return normal & depth;  // both evaluated: no branch on the first
}

static_assert(kLanes == kDiscLanes, "the disc points of a CombineLanes' lanes come from sampleDiscOffsetsLanes");

/// Lanes l < lanes of cl receive at the surface points of pixel[l]: their points, normals and
/// albedos (and in depth[l], when given, their depths). Returns the mask of the lanes whose
/// pixel has a surface. The SIMD kernel gathers the 16 lanes' points at once (pixel[l] for l >=
/// lanes must then be a pixel of the image; its lane is loaded and not in the mask).
inline uint32_t loadReceivers(const GBuffer& g, const size_t* pixel, int lanes, CombineLanes& cl,
                              float* depth = nullptr) {
  uint32_t valid = 0;
  if (simd::loadReceivers(g.points.data(), g.points.size(), pixel, lanes, cl, depth, &valid)) return valid;
  for (int l = 0; l < lanes; ++l) {
    const SurfacePoint& sp = g.points[pixel[l]];
    cl.setReceiver(l, sp);
    if (depth) depth[l] = sp.depth;
    valid |= uint32_t(sp.valid) << l;
  }
  return valid;
}

/// Neighbour (px + ox, py + oy) of pixel p = (px, py) in a W x H image: its index, and whether
/// it counts (inside the image and not the centre). A neighbour that does not count gives p
/// (whose key is then read, without a branch on the outcome).
inline size_t neighbourPixel(int px, int py, int ox, int oy, int W, int H, size_t p, bool& inside) {
  const int nx = px + ox, ny = py + oy;
  inside = (nx >= 0) & (ny >= 0) & (nx < W) & (ny < H) & !((nx == px) & (ny == py));
  return inside ? size_t(ny) * W + nx : p;
}

/// Prefetches, of a per-pixel array of a W-pixel-wide image, rows y0 .. y1 - 1 of the 4 x 4
/// block right of column x1 (the block forEachBlock most often runs next), for a block loop to
/// call as it starts a block: each block row is a jump in memory that the hardware prefetcher
/// does not follow.
template <class T>
void prefetchNextBlock(int W, int x1, int y0, int y1, const T* array) {
  if (x1 >= W) return;
  const size_t count = size_t(std::min(4, W - x1));
  for (int py = y0; py < y1; ++py) prefetchRange(array + size_t(py) * W + x1, count);
}

/// A disc offset in pixels: the nearest whole pixel to d * radius.
inline int discOffset(float d, float radius) { return int(std::floor(d * radius + 0.5f)); }

/// The support of a candidate source for unbiased reuse weights: the domain at x_j reaches
/// emitter e where pmf(prepare(x_j), e, M) > 0 (prepared with this thread's scratch), and, with
/// BSDF candidates, also where the sample is visible from x_j in its hemisphere (what a
/// cosine-distributed ray can hit first) to `tracer`, the one the BSDF rays are traced with.
template <CandidateSource Source>
class SourceSupport final : public SupportTest {
 public:
  SourceSupport(const Source& source, tbb::enumerable_thread_specific<typename Source::Scratch>& scratch, uint32_t M,
                const EmitterSet& set, const RayTracer& tracer, bool bsdfCandidates)
      : source_(source),
        scratch_(scratch),
        M_(M),
        set_(set),
        tracer_(tracer),
        bsdf_(bsdfCandidates),
        full_(hasFullSupport(source)) {}
  bool full() const override { return full_; }
  void reaches(const SurfacePoint& xj, const LightSample* y, int n, bool* reached) const override {
    std::optional<typename Source::Local> l;  // prepared at the first sample that needs it
    for (int a = 0; a < n; ++a) {
      reached[a] = sourceSurelyReaches(source_, xj, y[a].emitter);
      if (!reached[a]) {
        if (!l) l.emplace(source_.prepare(xj, scratch_.local()));
        reached[a] = sourceReaches(source_, *l, y[a].emitter, M_);
      }
      if (!reached[a] && bsdf_) {
        const Emitter& e = set_.emitters[y[a].emitter];
        const Vec3 p = e.point(y[a].b);
        reached[a] = dot(xj.n, p - xj.x) > 0 && tracer_.visible(xj.x, xj.n, p, e.n);
      }
    }
  }

 private:
  const Source& source_;
  tbb::enumerable_thread_specific<typename Source::Scratch>& scratch_;
  uint32_t M_;
  const EmitterSet& set_;
  const RayTracer& tracer_;
  bool bsdf_, full_;
};

template <CandidateSource Source>
class Restir final : public Estimator {
 public:
  /// `rebuild` makes the source anew from the emitters, for a moving scene where the source
  /// has no update() of its own.
  Restir(const RenderContext& ctx, RestirOptions opt, Source source, std::function<Source()> rebuild = {})
      : scene_(ctx.scene),
        set_(ctx.emitters),
        tracer_(ctx.tracer),
        opt_(opt),
        source_(std::move(source)),
        rebuild_(std::move(rebuild)) {
    if (ctx.motion && opt_.combine.visibility && opt_.combine.weights->needsDomains)
      throw InputError(
          "reuse.visibility=true needs the previous frame's geometry, which an animated scene does "
          "not keep; use reuse.visibility=false");
    if (opt_.stratify && !sourceStratified(*source_))
      throw InputError(
          "candidates.stratify=true needs a candidate source that stratifies its draws: use "
          "candidates.source=bvh (restir-bvh), or candidates.stratify=false");
    if (opt_.bsdf > 0 && opt_.bsdfNear > 0 && !hasFullSupport(*source_))
      throw InputError(
          "candidates.bsdf_near needs a candidate source with full support (a pixel without BSDF "
          "candidates must reach every emitter from its light candidates alone): use bvh.mode=defensive "
          "or adaptive, or candidates.bsdf_near=0");
    // A later spatial pass reuses reservoirs whose samples came from the neighbours' neighbours:
    // weights over the inputs' domains then need every domain to be all emitters (a source
    // with full support); and with own BSDF candidates a pixel has two reservoirs to iterate.
    if (opt_.passes > 1 && opt_.spatial && opt_.combine.weights->needsDomains && !hasFullSupport(*source_))
      throw InputError("reuse.passes=" + std::to_string(opt_.passes) +
                       " with reuse.weights=" + opt_.combine.weights->name +
                       " needs a candidate source with full support (every pass's domains are then all "
                       "emitters): use bvh.mode=defensive or adaptive, or reuse.passes=1");
    if (opt_.passes > 1 && opt_.bsdf > 0 && opt_.bsdfReuse == RestirOptions::BsdfReuse::Own)
      throw InputError("reuse.passes > 1 does not take candidates.bsdf_reuse=own; use shared or reuse.passes=1");
    // BSDF rays against the emitters alone: the first emitter along the ray, occluders or not.
    // Where anything else blocks it, its integrand is zero, so the estimate keeps its mean; and
    // p_B of a light candidate (the lobe's density, visibility left out) is exact wherever the
    // sample is visible, in every form.
    if (opt_.bsdf > 0 && opt_.bsdfRays != RestirOptions::BsdfRays::Scene) {
      std::vector<char> keep(scene_.triangles.size(), 0);
      for (size_t t = 0; t < keep.size(); ++t) keep[t] = set_.ofTriangle[t] >= 0;
      emitterTracer_ = std::make_unique<RayTracer>(scene_, keep);
    }
    makeBound();
  }

  /// The emitters moved: the source follows them (its update(), else rebuilt), and the history
  /// moves into this frame's measure.
  void sceneChanged(const SceneChange& change) override {
    const auto t0 = std::chrono::steady_clock::now();
    // 1. The source: its own update (e.g. a refit), or made anew; the per-thread caches of the
    //    old structure go.
    if constexpr (requires(Source & src) { src.update(); }) {
      source_->update();
    } else {
      if (!rebuild_) throw std::logic_error("Restir: the candidate source cannot follow moving emitters");
      source_.reset();
      source_.emplace(rebuild_());
    }
    scratch_.clear();
    if (emitterTracer_) emitterTracer_->update(scene_);
    makeBound();
    updateMs_.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    // 2. The history's samples follow their emitters: their targets at the history's domains
    //    come from the previous frame's emitters (ReuseInput::set), and their densities change
    //    by the shift's Jacobian A_old / A_new, so W scales by A_new / A_old.
    previous_ = &change.previous;
    bool resized = false;  // only scaled emitters change area (a pass over the emitters, not the pixels)
    for (size_t e = 0; e < set_.size() && !resized; ++e)
      resized = set_.emitters[e].area() != previous_->emitters[e].area();
    if (!resized) return;
    parallelFor(tbb::blocked_range<size_t>(0, prevFinal_.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t p = r.begin(); p < r.end(); ++p) {
        Reservoir& h = prevFinal_[p];
        if (!h.y.valid() || !(h.W > 0)) continue;
        const float ratio = set_.emitters[h.y.emitter].area() / previous_->emitters[h.y.emitter].area();
        if (ratio != 1.0f) h.W *= ratio;
      }
    });
  }

  int maxSamplesPerFrame() const override { return 1; }
  nlohmann::json stats() const override {
    std::vector<const typename Source::Scratch*> scratches;
    for (const auto& s : scratch_) scratches.push_back(&s);
    nlohmann::json j = sourceStats(*source_, std::span<const typename Source::Scratch* const>(scratches));
    if (!updateMs_.empty()) {
      std::vector<double> ms = updateMs_;
      std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
      j["light_update_ms"] = ms[ms.size() / 2];  // median over the frames that moved
    }
    if (opt_.bsdf > 0) {  // the share of the shading points that drew BSDF candidates (bsdfCount)
      uint64_t with = 0, traced = 0, all = 0;
      for (const CandidateLanes& c : candidateLanes_)
        with += c.bsdfPoints.with, traced += c.bsdfPoints.traced, all += c.bsdfPoints.all;
      j["bsdf_points_fraction"] = all > 0 ? double(with) / double(all) : 0.0;
      j["bsdf_traced_fraction"] = all > 0 ? double(traced) / double(all) : 0.0;  // bsdfMayCount
      if (emitterTracer_) j["emitter_tracer_build_ms"] = emitterTracer_->buildMs();
    }
    return j;
  }

  void render(const FrameInput& in, std::vector<Vec3>& out, StageTimes& times) override {
    if (set_.empty()) return;
    const GBuffer& g = in.current;
    const size_t n = g.points.size();
    const int W = g.width, H = g.height;
    // All buffers, the previous frame's too, are sized on the first frame (not on the second,
    // after the swaps below): only the first frame faults in new pages.
    current_.resize(n);
    final_.resize(n);
    prevFinal_.resize(n);
    const bool reuse = opt_.temporal || (opt_.spatial && opt_.k > 0);
    const bool shared = opt_.bsdfReuse == RestirOptions::BsdfReuse::Shared;
    ownBsdf_ = opt_.bsdf > 0 && reuse && !shared && hasFullSupport(*source_);
    sharedBsdf_ = opt_.bsdf > 0 && reuse && shared;
    if (ownBsdf_) own_.resize(n);
    if (partialPasses()) morePasses_.resize(n);
    const FrameKey frameKey(in.ctx.seed, in.frame);
    const RayTracer& reach = bsdfReach();
    const SourceSupport<Source> support(*source_, scratch_, opt_.M, set_, reach, opt_.bsdf > 0 && !ownBsdf_);

    // prevFinal_ and prevRelevant_ are the last frame's, whose G-buffer is in.previous.
    const bool haveHistory = opt_.temporal && in.previous && in.previous->points.size() == n;
    // Reuse in lanes: weights with a lanes form; unbiased ones with full support and no
    // visibility test (the lanes evaluate their domains' targets without either).
    const ReuseWeight& weight = *opt_.combine.weights;
    const bool lanes =
        opt_.lanes && weight.lanes && (!weight.needsDomains || (support.full() && !opt_.combine.visibility));
    const uint32_t temporalSlot = streamSlot(in.sample, Stream::Temporal);

    // 1. Initial candidates (RIS), with the source's per-pixel preparation (e.g. BVH query).
    //    With lanes, the 16 pixels of a 4 x 4 block draw their candidates one after another,
    //    then stream them through their reservoirs side by side (StreamingLanes, the same
    //    reservoirs); without, each pixel streams its own. Biased temporal reuse in lanes runs
    //    here too, on each block's reservoirs as they are made (temporalLanes).
    // BSDF candidates are drawn with each lane's light candidates and streamed after them.
    const bool candidateLanes = opt_.lanes;
    // A history from before the emitters moved is weighted with its own emitters: pixel by pixel.
    const bool fusedTemporal = lanes && candidateLanes && haveHistory && !(previous_ && weight.needsDomains);
    {
      SplitStageTimer t;
      sourceBeginFrame(*source_, frameKey);  // per-frame state (light tiles), timed with the candidates
      for (CandidateLanes& c : candidateLanes_) c.temporalCycles = 0;
      const uint32_t slot = streamSlot(in.sample, Stream::Candidates);
      if (candidateLanes) {
        const TemporalStep step{fusedTemporal ? in.previous : nullptr, temporalSlot};
        forEachBlock(W, H,
                     [&](int x0, int y0, int x1, int y1) { candidateBlock(g, frameKey, slot, step, x0, y0, x1, y1); });
      } else {
        forEachPixel(W, H, [&](int px, int py) { candidatePixel(g, frameKey, slot, size_t(py) * W + px); });
      }
      uint64_t temporalCycles = 0;
      for (const CandidateLanes& c : candidateLanes_) temporalCycles += c.temporalCycles;
      t.finish(temporalCycles, threadCount(), times.candidates, times.temporal);
    }

    // 2. Temporal reuse with reprojection, in place in current_, pixel by pixel (where step 1
    //    did not run it in lanes).
    {
      StageTimer t(times.temporal);
      if (haveHistory && !fusedTemporal) {
        forEachTile(W, H, [&](int x0, int y0, int x1, int y1) {
          temporalTile(g, *in.previous, frameKey, temporalSlot, support, x0, y0, x1, y1);
        });
      }
    }

    // 3. Spatial reuse: read current_, write final_; biased in lanes, one 4 x 4 block at a
    //    time (spatialBlock), the others pixel by pixel. Each pass after the first reads the
    //    last one's final_ (swapped into current_), with its own random numbers.
    {
      StageTimer t(times.spatial);
      if (!opt_.spatial || opt_.k == 0) {
        // current_ is rewritten by the next frame's candidates (or, with own BSDF candidates,
        // becomes its history).
        if (ownBsdf_)
          std::swap(final_, own_);
        else
          std::swap(final_, current_);
      } else {
        for (int pass = 0; pass < opt_.passes; ++pass) {
          if (pass > 0) std::swap(current_, final_);
          spatialPass(g, frameKey, spatialPassSlot(in.sample, uint32_t(pass)), lanes, support,
                      pass > 0 && partialPasses());
        }
      }
    }

    // 4. Shading with one shadow ray, in packets of 4 x 4 pixels.
    {
      StageTimer t(times.shading);
      forEachBlock(W, H, [&](int x0, int y0, int x1, int y1) {
        size_t pixel[16];
        Vec3 f[16], x[16], nx[16], y[16], ny[16];
        bool vis[16];
        int count = 0;
        for (int py = y0; py < y1; ++py)
          for (int px = x0; px < x1; ++px) {
            size_t p = size_t(py) * W + px;
            const SurfacePoint& sp = g.points[p];
            const Reservoir& r = final_[p];
            if (!sp.valid || !r.y.valid() || r.W <= 0) continue;
            const Emitter& e = set_.emitters[r.y.emitter];
            y[count] = e.point(r.y.b);
            f[count] = unshadowedContribution(sp, e, y[count]);
            if (maxComponent(f[count]) <= 0) continue;
            x[count] = sp.x, nx[count] = sp.n, ny[count] = e.n;
            pixel[count++] = p;
          }
        tracer_.visible16(x, nx, y, ny, count, vis);
        for (int i = 0; i < count; ++i)
          if (vis[i]) out[pixel[i]] = f[i] * final_[pixel[i]].W;
      });
    }
    // The next frame's history: this one's final reservoirs, or, with own BSDF candidates, the
    // light-only ones before spatial reuse.
    std::swap(prevFinal_, ownBsdf_ ? current_ : final_);
  }

 private:
  /// Where temporal reuse runs in the candidate blocks: the previous frame's G-buffer (null:
  /// not there) and the stream slot of its uniform numbers.
  struct TemporalStep {
    const GBuffer* previous;
    uint32_t slot;
  };

  /// Candidates drawn per block (one hash block); weighed in batches of twice as many.
  static constexpr uint32_t kBlock = 32;

  /// A BSDF candidate as the reservoir takes it: sample, resampling weight (0: none), target
  /// and keep number.
  struct BsdfCandidate {
    LightSample y;
    float w = 0, pHat = 0, u = 0;
  };
  /// Shading points that drew BSDF candidates, and all (for stats()).
  struct BsdfPoints {
    uint64_t with = 0, traced = 0, all = 0;
  };
  /// Per-thread buffers of the candidate lanes: the samples, pmf, pHat, weights and keep
  /// numbers of the kLanes pixels' M candidates, lane-major ([l * M + i]: candidate i of lane
  /// l), and the weights and keep numbers candidate-major for StreamingLanes (wT, uT:
  /// [i * kLanes + l]); with BSDF candidates, each lane's N of them.
  struct CandidateLanes {
    std::vector<float> bx, by, pmf, pHat, w, u, wT, uT;
    std::vector<float> wB, wBT;  // with own BSDF candidates (ownBsdf_): the weights of both techniques
    std::vector<uint32_t> e;
    std::vector<BsdfCandidate> bsdf;  // [l * N + j]: lane l's BSDF candidate j (j < count[l])
    uint32_t count[kLanes] = {};      // lane l's BSDF candidates (bsdfCount)
    bool trace[kLanes] = {};          // whether lane l traces them (bsdfCount)
    uint64_t temporalCycles = 0;      // this frame's cycles in temporalLanes, for the stage split
    BsdfPoints bsdfPoints;            // this thread's, over every frame (the pixel path's too)
    void resize(uint32_t M, uint32_t N) {
      const size_t n = size_t(M) * kLanes;
      bsdf.resize(size_t(N) * kLanes);
      if (w.size() == n) return;
      for (auto* v : {&bx, &by, &pmf, &pHat, &w, &u, &wT, &uT, &wB, &wBT}) v->assign(n, 0.0f);
      e.assign(n, 0u);
    }
  };

  /// Draws candidates i0 .. i0 + nb - 1 (nb <= kBlock) of a pixel from the source: emitters e
  /// (their records prefetched, for weighCandidates), their pmf, barycentrics (bx, by), and the
  /// uniform numbers uR of their keep tests. Candidate i uses dimensions 2i (emitter, triangle
  /// u1) and 2i + 1 (triangle u2, reservoir); a source that draws from words takes one more
  /// dimension per candidate after each block's.
  void drawCandidates(const typename Source::Local& local, Sampler& rng, uint32_t i0, int nb, uint32_t* e, float* pmf,
                      float* bx, float* by, float* uR) const {
    uint64_t h[2 * kBlock];
    float uE[kBlock];
    rng.nextHashes(h, 2 * nb);
    if (!simd::candidateNumbers(h, nb, uE, bx, by, uR))
      for (int j = 0; j < nb; ++j) {
        uE[j] = Sampler::first(h[2 * j]), uR[j] = Sampler::second(h[2 * j + 1]);
        const Vec2 b = sampleTriangleUniform(Sampler::second(h[2 * j]), Sampler::first(h[2 * j + 1]));
        bx[j] = b.x, by[j] = b.y;
      }
    if constexpr (kDrawsWords<Source>) {
      // Sources that need more than 24 random bits per candidate take a 64-bit word of
      // their own (the next dimensions; uE goes unused).
      uint64_t words[kBlock] = {};
      rng.nextHashes(words, nb);
      source_->sampleBlockWords(local, i0, opt_.M, words, nb, e, pmf);
    } else {
      source_->sampleBlock(local, i0, opt_.M, uE, nb, e, pmf);
    }
    for (int j = 0; j < nb; ++j) __builtin_prefetch(&set_.emitters[e[j]]);
  }

  /// pHat (vectorised over the candidates) and the resampling weights w_i = pHat / (M p), p = pmf / area, of n
  /// drawn candidates of the pixel at sp; with N(x) = N > 0 BSDF candidates, also their weights with both
  /// techniques' densities into wBoth (which may be w): w_i = pHat / candidateDensity, p_B coming with pHat.
  void weighCandidates(const SurfacePoint& sp, const uint32_t* e, const float* pmf, const float* bx, const float* by,
                       int n, uint32_t N, float* pHat, float* w, float* wBoth) const {
    const float invM = 1.0f / float(opt_.M), fM = float(opt_.M), fN = float(N);
    for (int i0 = 0; i0 < n; i0 += kTargetBatch) {
      const int nb = std::min(kTargetBatch, n - i0);
      float area[kTargetBatch], pB[kTargetBatch];
      targetPdfBatch(sp, set_, e + i0, bx + i0, by + i0, nb, pHat + i0, area, N > 0 ? pB : nullptr);
      if ((N == 0 || wBoth != w) && !simd::risWeights(pHat + i0, pmf + i0, area, invM, nb, w + i0))
        for (int j = 0; j < nb; ++j) w[i0 + j] = pHat[i0 + j] > 0 ? pHat[i0 + j] * invM * area[j] / pmf[i0 + j] : 0.0f;
      if (N == 0 || simd::bothWeights(pHat + i0, pmf + i0, area, pB, fM, fN, nb, wBoth + i0)) continue;
      for (int j = 0; j < nb; ++j) {
        const float p = pHat[i0 + j];
        wBoth[i0 + j] = p > 0 ? p / bothDensities(fM, pmf[i0 + j], area[j], fN, pB[j]) : 0.0f;
      }
    }
  }

  /// Initial reservoirs (current_) of the pixels of block [x0, x1) x [y0, y1), at
  /// most kLanes of them: each draws its candidates, then (one pixel later, so that the drawn
  /// emitters' records arrive meanwhile) weighs them; then all stream them side by side, their
  /// weights and keep numbers transposed to candidate-major rows; then, with
  /// `temporal.previous`, temporalLanes combines them with their histories.
  void candidateBlock(const GBuffer& g, FrameKey frameKey, uint32_t slot, const TemporalStep& temporal, int x0, int y0,
                      int x1, int y1) {
    const uint32_t M = opt_.M;
    CandidateLanes& c = candidateLanes_.local();
    typename Source::Scratch& scratch = scratch_.local();
    c.resize(M, opt_.bsdf);
    size_t pixel[kLanes] = {};  // lanes past the block's pixels: pixel 0 (loadReceivers and setStreams read them)
    int lanes = 0;
    prefetchNextBlock(g.width, x1, y0, y1, g.points.data());
    // The histories temporalLanes reads once the candidates are done, where the camera has
    // moved little: the previous frame's keys and reservoirs of this block's pixels.
    if (temporal.previous)
      for (int py = y0; py < y1; ++py) {
        const size_t first = size_t(py) * g.width + x0, count = size_t(x1 - x0);
        prefetchRange(&temporal.previous->keys[first], count);
        prefetchRange(&prevFinal_[first], count);
      }
    auto weigh = [&](int l) {
      const SurfacePoint& sp = g.points[pixel[l]];
      const size_t row = size_t(l) * M;
      if (!sp.valid) return;
      // With own or shared BSDF candidates, both techniques' weights beside the light-only ones;
      // shared ones where no candidate can pass the cutoff (bsdfMayCount) keep the light-only
      // weights, which sharedWeights would leave as they are.
      const uint32_t N = sharedBsdf_ && !c.trace[l] ? 0u : c.count[l];
      weighCandidates(sp, &c.e[row], &c.pmf[row], &c.bx[row], &c.by[row], int(M), N, &c.pHat[row], &c.w[row],
                      ownBsdf_ || (sharedBsdf_ && N > 0) ? &c.wB[row] : &c.w[row]);
      if (N == 0 && ownBsdf_) std::copy_n(&c.w[row], M, &c.wB[row]);
      if (N > 0 && sharedBsdf_)
        sharedWeights(sp, &c.e[row], &c.bx[row], &c.by[row], &c.pHat[row], &c.wB[row], int(M), &c.w[row]);
    };
    for (int py = y0; py < y1; ++py)
      for (int px = x0; px < x1; ++px) {
        const int l = lanes++;
        const size_t p = pixel[l] = size_t(py) * g.width + px;
        // The block's next point, while this one draws (the block's prefetch, one block ahead,
        // has mostly left L1 by now: the emitter records pass through it).
        const size_t next = px + 1 < x1 ? p + 1 : size_t(py + 1) * g.width + x0;
        if (px + 1 < x1 || py + 1 < y1) prefetchRange(&g.points[next], 1);
        const SurfacePoint& sp = g.points[p];
        const size_t row = size_t(l) * M;
        c.count[l] = 0, c.trace[l] = false;
        if (!sp.valid) {
          std::fill_n(&c.w[row], M, 0.0f);  // never kept
          if (ownBsdf_) std::fill_n(&c.wB[row], M, 0.0f);
        } else {
          const auto local = source_->prepare(sp, scratch);
          recordPoint(*source_, local, scratch);
          recordPasses(local, p);
          Sampler rng(frameKey, p, slot);
          for (uint32_t i0 = 0; i0 < M; i0 += kBlock)
            drawCandidates(local, rng, i0, int(std::min(kBlock, M - i0)), &c.e[row + i0], &c.pmf[row + i0],
                           &c.bx[row + i0], &c.by[row + i0], &c.u[row + i0]);
          c.count[l] = bsdfCount(sp, local, c.bsdfPoints, c.trace[l]);
          drawBsdfCandidates(sp, local, rng, c.count[l], c.trace[l], c.bsdf.data() + size_t(l) * opt_.bsdf);
        }
        if (l > 0) weigh(l - 1);
      }
    if (lanes > 0) weigh(lanes - 1);
    transposeRows16(c.w.data(), M, int(M), c.wT.data());
    transposeRows16(c.u.data(), M, int(M), c.uT.data());
    StreamingLanes s, sB;
    s.stream(c.wT.data(), c.uT.data(), int(M));
    if (ownBsdf_) {
      transposeRows16(c.wB.data(), M, int(M), c.wBT.data());
      sB.stream(c.wBT.data(), c.uT.data(), int(M));
    }
    // Lane l's reservoir of the light candidates streamed by `st`, then, with `bsdf`, its BSDF
    // candidates after them.
    auto reservoir = [&](const StreamingLanes& st, int l, bool bsdf, Reservoir& r) {
      StreamingReservoir sr;
      sr.wSum = st.wSum[l];
      if (st.kept[l] >= 0) {
        const size_t k = size_t(l) * M + size_t(st.kept[l]);
        sr.y = {c.e[k], {c.bx[k], c.by[k]}}, sr.pHatY = c.pHat[k];
      }
      const uint32_t N = bsdf ? c.count[l] : 0;
      for (uint32_t j = 0; j < N; ++j) {
        const BsdfCandidate& b = c.bsdf[size_t(l) * opt_.bsdf + j];
        sr.update(b.y, b.w, b.pHat, b.u);
      }
      finishInitial(g.points[pixel[l]], sr, N, r);
    };
    Reservoir r[kLanes], rB[kLanes];  // rB: with own BSDF candidates
    for (int l = 0; l < lanes; ++l) {
      if (!g.points[pixel[l]].valid) continue;
      reservoir(s, l, !ownBsdf_, r[l]);
      if (ownBsdf_) reservoir(sB, l, true, rB[l]);
    }
    if (temporal.previous) {
      const uint64_t c0 = cycleCount();
      temporalLanes(g, *temporal.previous, frameKey, temporal.slot, pixel, lanes, r);
      if (ownBsdf_) temporalLanes(g, *temporal.previous, frameKey, temporal.slot, pixel, lanes, rB);
      c.temporalCycles += cycleCount() - c0;
    }
    for (int l = 0; l < lanes; ++l) {
      current_[pixel[l]] = r[l];
      if (ownBsdf_) own_[pixel[l]] = rB[l];
    }
  }

  /// With BSDF candidates, every candidate's resampling weight is the balance heuristic over
  /// both techniques, w = pHat(y) / (M p_L(y) + N p_B(y)): this is the denominator, in area
  /// measure (p_L = pmf / area; p_B the cosine lobe's solid-angle density times |cos theta_y| /
  /// d^2, visibility left out: where it would matter, the integrand is zero).
  /// `pmf`: the source's pmf of emitter e (what a light candidate's draw returned); N: the
  /// pixel's BSDF candidates (bsdfCount).
  float candidateDensity(const SurfacePoint& sp, float pmf, uint32_t e, Vec2 b, uint32_t N) const {
    const Emitter& em = set_.emitters[e];
    return bothDensities(float(opt_.M), pmf, em.area(), float(N), cosineLobeDensity(sp, em, b));
  }
  /// M p_L + N p_B with p_L = pmf / area: candidateDensity's sum, which weighCandidates forms
  /// from the p_B the target kernel gives (one expression, so both give the same bits; the
  /// lanes of simd::bothWeights form it in the same order).
  static float bothDensities(float M, float pmf, float area, float N, float pB) { return M * (pmf / area) + N * pB; }

  /// `candidates.bsdf_reuse=shared`: the weights of a reservoir that its neighbours and the
  /// next frame reuse. The balance heuristic above leaves out visibility in p_B, but a BSDF ray
  /// reaches y only where y is visible (to `bsdfReach()`): a reservoir with those weights
  /// under-weighs the samples its pixel cannot see, which a neighbour may see. So, with the
  /// BSDF's balance share s_B(y) = N p_B / (M p_L + N p_B) and the cutoff tau:
  ///   s_B(y) >  tau:  light candidate  w = pHat / (M p_L + N p_B V(y))  (one visibility ray)
  ///                   BSDF candidate   w = pHat / (M p_L + N p_B)       (V = 1: the ray found y)
  ///   s_B(y) <= tau:  light candidate  w = pHat / (M p_L),  BSDF candidate w = 0.
  /// The two techniques' weights sum to 1 at every y, visible or not, so the reservoir's
  /// contribution weight is unbiased over the whole domain, for any pixel that reuses it; the
  /// rays go only to the candidates where the BSDF density is a large part of the sum (near
  /// emitters, and the fallback's rare candidates), where the tempering matters.
  /// In: the light-only weights w (pHat / (M p_L)) and both techniques' wB of n candidates;
  /// out: w as above.
  void sharedWeights(const SurfacePoint& sp, const uint32_t* e, const float* bx, const float* by, const float* pHat,
                     const float* wB, int n, float* w) const {
    const float keep = 1.0f - opt_.bsdfCutoff;
    auto needsRay = [&](int j) { return int(pHat[j] > 0) & int(wB[j] < keep * w[j]); };  // s_B > tau
    for (int j0 = 0; j0 < n; j0 += 64) {
      // 1. The candidates that need a ray: mostly none (a loop that vectorises says so), else
      //    few (a loop without branches finds them).
      const int j1 = std::min(n, j0 + 64);
      int any = 0;
      for (int j = j0; j < j1; ++j) any |= needsRay(j);
      if (!any) continue;
      int need[64];
      int count = 0;
      for (int j = j0; j < j1; ++j) {
        need[count] = j;
        count += needsRay(j);
      }
      // 2. Their visibility, 16 rays a packet.
      for (int i0 = 0; i0 < count; i0 += 16) {
        const int m = std::min(16, count - i0);
        Uninitialized<Vec3, 16> x, nx, y, ny;
        bool vis[16];
        for (int i = 0; i < m; ++i) {
          const Emitter& em = set_.emitters[e[need[i0 + i]]];
          x[i] = sp.x, nx[i] = sp.n, y[i] = em.point({bx[need[i0 + i]], by[need[i0 + i]]}), ny[i] = em.n;
        }
        bsdfReach().visible16(x, nx, y, ny, m, vis);
        for (int i = 0; i < m; ++i)
          if (vis[i]) w[need[i0 + i]] = wB[need[i0 + i]];
      }
    }
  }
  /// sharedWeights' test for a BSDF candidate: s_B > tau, i.e. M p_L < (1 - tau) (M p_L + N p_B),
  /// with `density` = bothDensities (M p_L + N p_B).
  bool bsdfCounts(float pmf, float area, float density) const {
    return float(opt_.M) * (pmf / area) < (1.0f - opt_.bsdfCutoff) * density;
  }

  /// N(x), the BSDF candidates of the pixel at sp (prepared as `local`): `candidates.bsdf`, or
  /// with `candidates.bsdf_near` those only where the source has an emitter within kappa times
  /// its size of x (and `candidates.bsdf_far`, by default none, elsewhere). N(x) is a function
  /// of x alone, and the light candidates reach every emitter without them (full support), so
  /// the balance heuristic with N(x) in it stays exact.
  /// `trace`: whether their rays are worth tracing (bsdfMayCount). `count` counts the points,
  /// those with BSDF candidates and those that trace them.
  uint32_t bsdfCount(const SurfacePoint& sp, const typename Source::Local& local, BsdfPoints& count,
                     bool& trace) const {
    trace = false;
    if (opt_.bsdf == 0) return 0;
    const uint32_t N =
        opt_.bsdfNear > 0 && !sourceNearEmitter(*source_, local, sp, opt_.bsdfNear) ? opt_.bsdfFar : opt_.bsdf;
    trace = N > 0 && (!sharedBsdf_ || bsdfMayCount(sp, local, N));
    count.with += N > 0, count.traced += trace, ++count.all;
    return N;
  }

  /// `shared` weights: can a candidate at sp pass the cutoff, s_B(y) > tau for some point y of
  /// some emitter (BsdfBound)? Where none can, every BSDF candidate's weight is 0 and no light
  /// candidate takes a visibility ray: skipping the BSDF rays leaves the reservoir as it was
  /// (N stays the pixel's count, in its confidence M + N and its light candidates' densities).
  /// The bound scans every emitter with its exact pmf, so it is made only for few emitters
  /// (BsdfBound::kMaxEmitters; `bound_` empty otherwise: true). With the source's table of pmfs
  /// it tests all emitters at once (the SIMD kernel); without, it asks pmf() only for the
  /// emitters past the geometric culls.
  bool bsdfMayCount(const SurfacePoint& sp, const typename Source::Local& local, uint32_t N) const {
    if (bound_.empty()) return true;
    const float tau = opt_.bsdfCutoff, bsdfSide = 1.001f * (1.0f - tau) * float(N),
                lightSide = tau * float(opt_.M) * kPi;
    if (const float* pmfs = sourcePmfTable(*source_, local, opt_.M, bound_.size()))
      return bound_.mayCount(sp.x, sp.n, lightSide, bsdfSide, pmfs);
    return bound_.mayCountScalar(sp.x, sp.n, lightSide, bsdfSide,
                                 [&](uint32_t e) { return source_->pmf(local, e, opt_.M); });
  }
  void makeBound() {
    bound_ = {};
    if (opt_.bsdf > 0 && opt_.bsdfBound && opt_.bsdfCutoff > 0) bound_.build(set_);
  }

  /// The N BSDF candidates of the pixel at sp (prepared as `local`), from rng after its light
  /// candidates: the emitter that each of N cosine-distributed rays hits first.
  /// Without `trace` (bsdfCount) none: N empty candidates.
  void drawBsdfCandidates(const SurfacePoint& sp, const typename Source::Local& local, Sampler& rng, uint32_t N,
                          bool trace, BsdfCandidate* out) const {
    if (!trace) {
      std::fill_n(out, N, BsdfCandidate{});
      return;
    }
    // Candidate j's two dimensions, 2j and 2j + 1 from here, in one block of hashes.
    uint64_t hashes[2 * kMaxBsdf];
    rng.nextHashes(hashes, int(2 * N));
    // The directions first, side by side (independent of the rays), then the rays.
    const Frame frame(sp.n);
    Uninitialized<Vec3, kMaxBsdf> wi;
    // Stratified: candidate j from cell (j mod a, j / a) of an a x b grid over (u1, u2), a the
    // largest divisor of N up to sqrt(N) (2 x 2 for 4).
    uint32_t a = 1;
    if (opt_.stratify)
      for (uint32_t d = 1; d * d <= N; ++d) a = N % d == 0 ? d : a;
    const double invA = 1.0 / double(a), invB = double(a) / double(N);
    for (uint32_t j = 0; j < N; ++j) {
      float u1 = Sampler::first(hashes[2 * j]), u2 = Sampler::second(hashes[2 * j]);
      if (opt_.stratify) u1 = stratumOf(u1, j % a, invA), u2 = stratumOf(u2, j / a, invB);
      wi[j] = frame.toWorld(sampleCosineHemisphere(u1, u2));
    }
    const Vec3 o = sp.x + sp.n * tracer_.epsilon();
    for (uint32_t j = 0; j < N; ++j) {
      BsdfCandidate& b = out[j];
      b = {};
      float t;
      if (!bsdfHit(sp, o, wi[j], b.y, b.pHat, t)) continue;
      const float pmf = source_->pmf(local, b.y.emitter, opt_.M);
      const float density = candidateDensity(sp, pmf, b.y.emitter, b.y.b, N);
      // `shared`: none where the BSDF's balance share is at most the cutoff (sharedWeights),
      // so no shadow ray there; `emitters-visible`: none where something blocks the emitter.
      if ((sharedBsdf_ && !bsdfCounts(pmf, set_.emitters[b.y.emitter].area(), density)) ||
          (opt_.bsdfRays == RestirOptions::BsdfRays::EmittersVisible && tracer_.occludedBefore(o, wi[j], t))) {
        b = {};
        continue;
      }
      b.w = b.pHat / density;
      b.u = Sampler::first(hashes[2 * j + 1]);
    }
  }

  /// The emitter point that a BSDF ray along direction wi from origin o (sp's point moved off
  /// its surface) hits first, of the scene or of the emitters (`candidates.bsdf_rays`), with its
  /// target and distance t; false where wi is not above the surface, the ray misses or hits no
  /// emitter, or the target is 0. With `emitters-visible` the caller then tests what blocks it.
  bool bsdfHit(const SurfacePoint& sp, Vec3 o, Vec3 wi, LightSample& y, float& pHat, float& t) const {
    if (!(dot(sp.n, wi) > 0)) return false;
    const Hit h = bsdfTracer().intersect(o, wi);
    const int32_t e = h.valid() ? set_.ofTriangle[h.prim] : -1;
    if (e < 0) return false;
    y = {uint32_t(e), {h.u, h.v}}, t = h.t;
    pHat = targetPdf(sp, set_, y);
    return pHat > 0;
  }

  /// The initial reservoir of pixel p, its candidates streamed through one reservoir.
  void candidatePixel(const GBuffer& g, FrameKey frameKey, uint32_t slot, size_t p) {
    const SurfacePoint& sp = g.points[p];
    Reservoir r;
    if (sp.valid) {
      typename Source::Scratch& scratch = scratch_.local();
      const auto local = source_->prepare(sp, scratch);
      recordPoint(*source_, local, scratch);
      recordPasses(local, p);
      Sampler rng(frameKey, p, slot);
      StreamingReservoir s, sB;  // sB: with own BSDF candidates (ownBsdf_)
      bool trace = false;
      const uint32_t N = opt_.bsdf > 0 ? bsdfCount(sp, local, candidateLanes_.local().bsdfPoints, trace) : 0;
      for (uint32_t i0 = 0; i0 < opt_.M; i0 += kBlock) {
        const int nb = int(std::min(kBlock, opt_.M - i0));
        uint32_t e[kBlock];
        float pmf[kBlock], bx[kBlock], by[kBlock], pHat[kBlock], w[kBlock], wB[kBlock], uR[kBlock];
        drawCandidates(local, rng, i0, nb, e, pmf, bx, by, uR);
        weighCandidates(sp, e, pmf, bx, by, nb, N, pHat, w, ownBsdf_ || sharedBsdf_ ? wB : w);
        if (N == 0 && ownBsdf_) std::copy_n(w, nb, wB);
        if (N > 0 && sharedBsdf_) sharedWeights(sp, e, bx, by, pHat, wB, nb, w);
        const int kept = s.updateWeights(w, pHat, uR, nb);
        if (kept >= 0) s.y = {e[kept], {bx[kept], by[kept]}};
        if (!ownBsdf_) continue;
        const int keptB = sB.updateWeights(wB, pHat, uR, nb);
        if (keptB >= 0) sB.y = {e[keptB], {bx[keptB], by[keptB]}};
      }
      Uninitialized<BsdfCandidate, kMaxBsdf> bsdf;
      drawBsdfCandidates(sp, local, rng, N, trace, bsdf);
      StreamingReservoir& withBsdf = ownBsdf_ ? sB : s;
      for (uint32_t j = 0; j < N; ++j) withBsdf.update(bsdf[j].y, bsdf[j].w, bsdf[j].pHat, bsdf[j].u);
      finishInitial(sp, s, ownBsdf_ ? 0 : N, r);
      if (ownBsdf_) finishInitial(sp, sB, N, own_[p]);
    } else if (ownBsdf_) {
      own_[p] = r;
    }
    current_[p] = r;
  }

  /// One spatial reuse pass: every pixel's final_ from its canonical reservoir and k
  /// neighbours' current_, with the random numbers of stream slot `slot`; in lanes, one 4 x 4
  /// block at a time (spatialBlock), else pixel by pixel. With `partial`, only the pixels of
  /// morePasses_ combine; the others keep their reservoir.
  void spatialPass(const GBuffer& g, FrameKey frameKey, uint32_t slot, bool lanes, const SupportTest& support,
                   bool partial) {
    const int W = g.width, H = g.height;
    if (lanes) {
      forEachBlock(W, H,
                   [&](int x0, int y0, int x1, int y1) { spatialBlock(g, frameKey, slot, partial, x0, y0, x1, y1); });
      return;
    }
    forEachPixel(W, H, [&](int px, int py) {
      const size_t p = size_t(py) * W + px;
      const SurfacePoint& sp = g.points[p];
      if (!sp.valid || (partial && !morePasses_[p])) {
        final_[p] = canonical(p);
        return;
      }
      Sampler rng(frameKey, p, slot);
      Uninitialized<Vec2, 64> disc;
      sampleDiscOffsets(rng, opt_.k, disc);
      Uninitialized<ReuseInput, 65> inputs;
      int count = 0;
      inputs[count++] = {&canonical(p), &sp};
      for (int i = 0; i < opt_.k; ++i) {
        bool inside;
        const size_t q = neighbourPixel(px, py, discOffset(disc[i].x, opt_.radius), discOffset(disc[i].y, opt_.radius),
                                        W, H, p, inside);
        inputs[count] = {&current_[q], &g.points[q]};
        count += int(inside & similar(sp.n, g.keys[q], sp.depth, opt_));
      }
      final_[p] = combineReservoirs(sp, inputs, count, set_, tracer_, support, opt_.combine, rng);
    });
  }

  /// Spatial reuse of the pixels of block [x0, x1) x [y0, y1) (at most kLanes), final_ from
  /// current_, in one combineLanes: lane l is the block's pixel l in row order.
  /// Each surface pixel combines its reservoir with those of its k disc neighbours that pass
  /// the tests, as combineReservoirs with the same inputs would; a pixel without a surface
  /// (its inputs not in use) keeps its reservoir.
  void spatialBlock(const GBuffer& g, FrameKey frameKey, uint32_t slot, bool partial, int x0, int y0, int x1, int y1) {
    NeighbourLanes& nb = neighbours_.local();
    CombineLanes& cl = lanes_.local();
    const int lanes = (x1 - x0) * (y1 - y0);
    // Prefetch what the next block (right of this one) reads first: its surface points, and
    // the neighbours' keys and reservoirs (and, for weights over the neighbours' domains, their
    // surface points) that no block of the block row above read (rows y0 + 5 to y0 + 8 of its
    // new columns, for the default radius of 5).
    prefetchNextBlock(g.width, x1, y0, y1, g.points.data());
    if (x1 + 5 < g.width) {
      const int c0 = x1 + 5, c1 = std::min(x1 + 9, g.width);
      const size_t count = size_t(c1 - c0);
      const bool points = opt_.combine.weights->needsDomains;
      for (int py = y0 + 5; py < std::min(y0 + 9, g.height); ++py) {
        const size_t first = size_t(py) * g.width + c0;
        prefetchRange(&g.keys[first], count);
        prefetchRange(&current_[first], count);
        if (points) prefetchRange(&g.points[first], count);
      }
    }
    size_t pixel[kLanes] = {};  // lanes past the block's pixels: pixel 0 (loadReceivers reads them)
    for (int py = y0, l = 0; py < y1; ++py)
      for (int px = x0; px < x1; ++px, ++l) nb.px[l] = px, nb.py[l] = py, pixel[l] = size_t(py) * g.width + size_t(px);
    uint32_t valid = loadReceivers(g, pixel, lanes, cl, nb.depth);
    if (partial)  // the pixels that sit this pass out keep their reservoir, as sky pixels do
      for (int l = 0; l < lanes; ++l)
        if (!morePasses_[pixel[l]]) valid &= ~(1u << l);
    if (valid != 0) {
      cl.lanes = lanes, cl.slots = opt_.k + 1, cl.domains = opt_.combine.weights->needsDomains;
      for (int l = 0; l < lanes; ++l) cl.setInput(0, l, canonical(pixel[l]), (valid >> l) & 1u, g.points[pixel[l]]);
      cl.setStreams(frameKey, pixel, slot);
      sampleDiscOffsetsLanes(cl.key, cl.dim, lanes, opt_.k, nb.dx, nb.dy);
      gatherNeighbours(g, nb, valid, cl);
      Reservoir out[kLanes];
      combineLanes(cl, set_, *opt_.combine.weights, out);
      for (int l = 0; l < lanes; ++l) final_[pixel[l]] = ((valid >> l) & 1u) ? out[l] : canonical(pixel[l]);
    } else {
      for (int l = 0; l < lanes; ++l) final_[pixel[l]] = canonical(pixel[l]);
    }
  }

  /// Temporal reuse, in place in current_ (and own_, with own BSDF candidates), for the pixels
  /// of tile [x0, x1) x [y0, y1), pixel by pixel: each combines its initial reservoir with the
  /// previous frame's history at its reprojected pixel when that pixel is similar
  /// (reprojectedHistory), else keeps its initial one.
  void temporalTile(const GBuffer& g, const GBuffer& prev, FrameKey frameKey, uint32_t slot, const SupportTest& support,
                    int x0, int y0, int x1, int y1) {
    for (int py = y0; py < y1; ++py)
      for (int px = x0; px < x1; ++px) {
        const size_t p = size_t(py) * g.width + px;
        const SurfacePoint& sp = g.points[p];
        size_t pp;
        if (!reprojectedHistory(g, prev, sp, pp)) continue;
        auto withHistory = [&](Reservoir& r) {
          Reservoir history = prevFinal_[pp];
          history.M = std::min(history.M, opt_.cap * r.M);
          Sampler rng(frameKey, p, slot);
          ReuseInput inputs[2] = {{&r, &sp}, {&history, &prev.points[pp], previous_}};
          r = combineReservoirs(sp, inputs, 2, set_, tracer_, support, opt_.combine, rng);
        };
        withHistory(current_[p]);
        if (ownBsdf_) withHistory(own_[p]);
      }
  }

  /// Does the surface point sp of the current frame reuse the previous frame's reservoir, and of
  /// which pixel (pp)? It must have a surface, project into the previous image, and pass the
  /// similarity test against the pixel it lands in. Written without branches, for loops over
  /// SIMD lanes (pp = 0 where sp has no surface or does not land in the image).
  bool reprojectedHistory(const GBuffer& g, const GBuffer& prev, const SurfacePoint& sp, size_t& pp) const {
    float qx, qy;
    bool inFront;
    prev.camera.projectLane(sp.x, qx, qy, inFront);
    // 0 <= floor(q) < W is 0 <= q < W (no conversion of q before it is known to be in range).
    const bool inside = sp.valid & inFront & (qx >= 0) & (qy >= 0) & (qx < float(g.width)) & (qy < float(g.height));
    pp = inside ? size_t(int(qy)) * size_t(g.width) + size_t(int(qx)) : 0;
    const float expectedDepth = length(sp.x - prev.camera.origin());
    return inside & similar(sp.n, prev.keys[pp], expectedDepth, opt_);
  }

  /// temporalLanes' steps 1 and 2 (tests, inputs) in the SIMD kernel (simd::temporalInputs),
  /// for the lanes in `valid` of receivers that loadReceivers put in cl. Returns false, having
  /// done nothing, where the kernel does not run (`scalar` pinned, or an image too large for its
  /// gather indices).
  bool temporalInputsSimd(const GBuffer& g, const GBuffer& prev, uint32_t valid, const Reservoir* r, CombineLanes& cl,
                          uint32_t* pass) const {
    const CameraModel& cam = prev.camera;
    simd::Reprojection rp;
    for (int c = 0; c < 3; ++c)
      rp.origin[c] = cam.origin()[c], rp.forward[c] = cam.forward()[c], rp.right[c] = cam.right()[c],
      rp.up[c] = cam.up()[c];
    rp.tanHalf = cam.tanHalf(), rp.aspect = cam.aspect();
    rp.cameraWidth = float(cam.width()), rp.cameraHeight = float(cam.height());
    rp.width = g.width, rp.height = g.height;
    return simd::temporalInputs(rp, similarity(), opt_.cap, prev.keys.data(), prevFinal_.data(),
                                cl.domains ? prev.points.data() : nullptr, valid, r, cl, pass);
  }

  simd::Similarity similarity() const { return {opt_.normalCos, opt_.depthRel}; }

  /// Temporal reuse of the initial reservoirs r[0..lanes) of the pixels pixel[l] of one block,
  /// in place, in one combineLanes: the lanes whose reprojected pixel passes the
  /// tests (reprojectedHistory's, lane by lane) combine r[l] with its history, as
  /// temporalTile's combineReservoirs would; the others (their inputs not in use) keep r[l].
  /// Lanes past `lanes` read pixel[l] = 0 and take no input.
  void temporalLanes(const GBuffer& g, const GBuffer& prev, FrameKey frameKey, uint32_t slot, const size_t* pixel,
                     int lanes, Reservoir* r) {
    CombineLanes& cl = lanes_.local();
    cl.lanes = lanes, cl.slots = 2, cl.domains = opt_.combine.weights->needsDomains;
    alignas(64) uint32_t pass[kLanes];
    const uint32_t valid = loadReceivers(g, pixel, lanes, cl);
    if (!temporalInputsSimd(g, prev, valid, r, cl, pass)) {
      alignas(64) size_t pp[kLanes];
      // 1. The reprojection and the tests.
      uint32_t any = 0;
      for (int l = 0; l < kLanes; ++l) {
        pass[l] = ((valid >> l) & 1u) & uint32_t(reprojectedHistory(g, prev, g.points[pixel[l]], pp[l]));
        any |= pass[l];
      }
      if (!any) return;
      // 2. The inputs: r[l], and its history with M capped at cap x r[l].M.
      CombineLanes::Slot &s0 = cl.slot[0], &s1 = cl.slot[1];
      for (int l = 0; l < kLanes; ++l) {
        const Reservoir& h = prevFinal_[pp[l]];
        s0.emitter[l] = r[l].y.emitter, s0.bx[l] = r[l].y.b.x, s0.by[l] = r[l].y.b.y, s0.W[l] = r[l].W,
        s0.M[l] = r[l].M;
        s1.emitter[l] = h.y.emitter, s1.bx[l] = h.y.b.x, s1.by[l] = h.y.b.y, s1.W[l] = h.W;
        s1.M[l] = std::min(h.M, opt_.cap * r[l].M);
        s0.use[l] = s1.use[l] = pass[l];
        if (cl.domains) {  // the history's domain: its surface point in the previous frame
          for (int c = 0; c < 3; ++c)
            s1.x[c][l] = prev.points[pp[l]].x[c], s1.n[c][l] = prev.points[pp[l]].n[c],
            s1.albedo[c][l] = prev.points[pp[l]].albedo[c];
          s1.pHat[l] = h.pHat;
        }
      }
    } else {
      uint32_t any = 0;
      for (int l = 0; l < kLanes; ++l) any |= pass[l];
      if (!any) return;
    }
    cl.setStreams(frameKey, pixel, slot);
    Reservoir out[kLanes];
    combineLanes(cl, set_, *opt_.combine.weights, out);
    for (int l = 0; l < lanes; ++l)
      if (pass[l]) r[l] = out[l];
  }

  /// The initial reservoir of a pixel from its streamed candidates: W = wSum / pHat(y) and
  /// M (M + N with its N BSDF candidates), its sample dropped (W = 0) when `reuse.visibility`
  /// finds it occluded. Into r field by field (a Reservoir made on the stack and copied would be
  /// read back wide from narrow stores, which stalls the candidate stage at every pixel).
  void finishInitial(const SurfacePoint& sp, const StreamingReservoir& s, uint32_t N, Reservoir& r) const {
    r.y = s.y, r.W = s.contributionWeight(), r.M = float(opt_.M + N), r.pHat = s.pHatY;
    if (opt_.combine.visibility && r.W > 0 && !sampleVisible(tracer_, sp, set_, r.y)) r.W = 0;
  }

  /// Slots 1..k of the lanes of cl: neighbour i of lane l (offsets in nb) with its key test
  /// (as similar() decides it) and its reservoir from current_, in use only in the lanes of
  /// mask `receives`. The SIMD kernel (simd::neighbourInputs) gathers the keys and reservoirs of
  /// the 16 lanes at once; the answer is the same either way.
  void gatherNeighbours(const GBuffer& g, const NeighbourLanes& nb, uint32_t receives, CombineLanes& cl) const {
    const int W = g.width, H = g.height, lanes = cl.lanes;
    if (simd::neighbourInputs(g.keys.data(), current_.data(), cl.domains ? g.points.data() : nullptr, W, H, nb,
                              receives, opt_.k, opt_.radius, similarity(), cl))
      return;
    for (int i = 0; i < opt_.k; ++i)
      for (int l = 0; l < lanes; ++l) {
        const size_t p = size_t(nb.py[l]) * W + nb.px[l];
        bool inside;
        const size_t q = neighbourPixel(nb.px[l], nb.py[l], discOffset(nb.dx[i][l], opt_.radius),
                                        discOffset(nb.dy[i][l], opt_.radius), W, H, p, inside);
        const Vec3 n(cl.n[0][l], cl.n[1][l], cl.n[2][l]);
        cl.setInput(i + 1, l, current_[q], ((receives >> l) & 1u) & inside & similar(n, g.keys[q], nb.depth[l], opt_),
                    g.points[q]);
      }
  }

  const Scene& scene_;
  const EmitterSet& set_;
  const RayTracer& tracer_;
  std::unique_ptr<RayTracer> emitterTracer_;  // over the emitters alone (`candidates.bsdf_rays` not `scene`)
  /// The tracer of the BSDF rays.
  const RayTracer& bsdfTracer() const { return emitterTracer_ ? *emitterTracer_ : tracer_; }
  /// What a BSDF ray can reach: what the scene lets it see, or with `emitters`, the emitters do.
  const RayTracer& bsdfReach() const {
    return opt_.bsdfRays == RestirOptions::BsdfRays::Emitters ? bsdfTracer() : tracer_;
  }
  RestirOptions opt_;
  std::optional<Source> source_;
  std::function<Source()> rebuild_;
  const EmitterSet* previous_ = nullptr;  // the previous frame's emitters, once the scene has moved
  std::vector<double> updateMs_;          // sceneChanged's light-structure updates
  // current_: each pixel's initial reservoir, then (temporal reuse, in place) its temporal one;
  // final_: after spatial reuse; prevFinal_: the previous frame's final_ (the history). With own
  // BSDF candidates (ownBsdf_, see the top of this file), current_ holds the light candidates
  // only (and becomes the history), and own_ the pixel's reservoir with its BSDF candidates too,
  // after temporal reuse: its spatial reuse's canonical input.
  LargeArray<Reservoir> current_, final_, prevFinal_, own_;  // on huge pages (reuse reads them at random)
  bool ownBsdf_ = false;
  // BSDF candidates in the reused reservoir (`candidates.bsdf_reuse=shared` under reuse):
  // the weights of sharedWeights.
  bool sharedBsdf_ = false;
  BsdfBound bound_;  // makeBound
  /// The canonical input of pixel p's spatial reuse.
  const Reservoir& canonical(size_t p) const { return ownBsdf_ ? own_[p] : current_[p]; }
  // `reuse.passes_share`: whether pixel p runs the spatial passes after the first (its
  // candidates' fallback share, sourceFallbackShare, at least the key's value), set by the
  // candidate stage where partialPasses().
  std::vector<uint8_t> morePasses_;
  bool partialPasses() const { return opt_.passes > 1 && opt_.passesShare > 0; }
  template <class Local>
  void recordPasses(const Local& local, size_t p) {
    if (partialPasses()) morePasses_[p] = sourceFallbackShare(*source_, local) >= opt_.passesShare;
  }
  tbb::enumerable_thread_specific<typename Source::Scratch> scratch_;
  tbb::enumerable_thread_specific<CandidateLanes> candidateLanes_;
  tbb::enumerable_thread_specific<CombineLanes> lanes_;
  tbb::enumerable_thread_specific<NeighbourLanes> neighbours_;
};

/// Restir over the source that `MakeSource(emitters, tracer, params)` returns, its keys read
/// from params: the estimator of one candidate_registry.cpp entry.
template <auto MakeSource>
std::unique_ptr<Estimator> restirWith(const RenderContext& ctx, const RestirOptions& opt, Params& params) {
  using Source = decltype(MakeSource(ctx.emitters, ctx.tracer, params));
  // The rebuild reads the keys again from a copy (the values are those read now).
  std::function<Source()> rebuild;
  if (ctx.motion)
    rebuild = [&set = ctx.emitters, &tracer = ctx.tracer, keys = params]() mutable {
      return MakeSource(set, tracer, keys);
    };
  return std::make_unique<Restir<Source>>(ctx, opt, MakeSource(ctx.emitters, ctx.tracer, params), std::move(rebuild));
}

}  // namespace restir
