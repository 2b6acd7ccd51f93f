// ReSTIR (Bitterli et al. 2020) over any candidate source, in GRIS form (Lin et al. 2022):
//   1. candidates: RIS over M candidates from the source pdf p:  w_i = pHat(x_i) / (M p(x_i)),
//      W = sum w_i / pHat(y)                                        [Bitterli eq. 6, Alg. 3]
//   2. temporal: combine with the previous frame's reservoir at the reprojected pixel, its M
//      capped at `reuse.cap` x the current M; rejected by depth and normal similarity.
//   3. spatial: combine with k neighbours in a disc of `reuse.radius` pixels (same tests),
//      reading one buffer and writing another; the centre reservoir is always included.
//   4. shading: L = f_r L_e G V(x, y) W, one shadow ray.
// With reuse disabled this is plain RIS (`ris`). `reuse.weights=biased|unbiased` selects 1/M
// or generalized balance heuristic weights (resampling.h).
#pragma once
#include <tbb/enumerable_thread_specific.h>

#include <string>
#include <vector>

#include "core/error.h"
#include "core/params.h"
#include "core/sampling.h"
#include "estimators/resampling.h"
#include "render/frame_loop.h"
#include "render/parallel.h"

namespace restir {

struct RestirOptions {
  uint32_t M = 32;             // `candidates.count`
  bool temporal = true;        // `reuse.temporal`
  bool spatial = true;         // `reuse.spatial`
  int k = 8;                   // `reuse.k`
  float radius = 5;            // `reuse.radius` (pixels)
  float cap = 20;              // `reuse.cap`: previous M <= cap * M
  float normalCos = 0.9063f;   // cos of `reuse.normal_deg` (25 degrees, Bitterli et al.)
  float depthRel = 0.1f;       // `reuse.depth`: relative depth difference
  CombineOptions combine;      // `reuse.weights`, `reuse.visibility`

  /// Reads the keys; `withReuse` false (RIS) reads only candidates.count.
  static RestirOptions read(Params& p, bool withReuse) {
    RestirOptions o;
    o.M = uint32_t(p.getInt("candidates.count", 32, 1, 4096));
    if (!withReuse) {
      o.temporal = o.spatial = false;
      return o;
    }
    o.temporal = p.getBool("reuse.temporal", true);
    o.spatial = p.getBool("reuse.spatial", true);
    o.k = int(p.getInt("reuse.k", 8, 0, 64));
    o.radius = float(p.getFloat("reuse.radius", 5.0, 0.0, 1000.0));
    o.cap = float(p.getFloat("reuse.cap", 20.0, 0.0, 1e6));
    o.normalCos = float(std::cos(p.getFloat("reuse.normal_deg", 25.0, 0.0, 180.0) * kPi / 180.0));
    o.depthRel = float(p.getFloat("reuse.depth", 0.1, 0.0, 1e6));
    std::string w = p.getString("reuse.weights", "biased", {"biased", "unbiased", "pairwise"});
    o.combine.weights = w == "biased" ? ReuseWeights::Biased : (w == "unbiased" ? ReuseWeights::Unbiased : ReuseWeights::Pairwise);
    o.combine.visibility = p.getBool("reuse.visibility", false);
    return o;
  }
};

/// Neighbour similarity (Bitterli et al. 2020, section 6): normals within the angle, depths
/// within the relative difference (depthA: the receiver's depth as the neighbour's camera
/// would see it). Fails for a neighbour without a surface (its key's depth is NaN).
inline bool similar(const SurfacePoint& a, const NeighbourKey& b, float depthA, const RestirOptions& o) {
  return (dot(a.n, b.n) >= o.normalCos) & (std::fabs(depthA - b.depth) <= o.depthRel * depthA);
}

/// Pixels waiting for their biased combination in the SIMD lanes of a CombineLanes: begin()
/// gives a pixel its lane (the caller then sets its `slots` inputs), end() runs the lanes when
/// all are taken, flush() runs what is left; each result goes to dst[pixel].
struct LaneQueue {
  CombineLanes& lanes;
  const EmitterSet& set;
  std::vector<Reservoir>& dst;
  size_t pixel[kLanes];
  LaneQueue(CombineLanes& l, int slots, const EmitterSet& s, std::vector<Reservoir>& d) : lanes(l), set(s), dst(d) {
    lanes.lanes = 0;
    lanes.slots = slots;
  }
  int begin(size_t p, const SurfacePoint& q, const Sampler& rng) {
    const int l = lanes.lanes;
    pixel[l] = p;
    lanes.setReceiver(l, q, rng);
    return l;
  }
  void end() {
    if (++lanes.lanes == kLanes) flush();
  }
  void flush() {
    Reservoir out[kLanes];
    combineBiasedLanes(lanes, set, out);
    for (int l = 0; l < lanes.lanes; ++l) dst[pixel[l]] = out[l];
    lanes.lanes = 0;
  }
};

template <class Source>
class Restir final : public Estimator {
 public:
  Restir(const RenderContext& ctx, RestirOptions opt, Source source)
      : set_(ctx.emitters), tracer_(ctx.tracer), opt_(opt), source_(std::move(source)) {}

  int maxSamplesPerFrame() const override { return 1; }
  nlohmann::json stats() const override { return source_.stats(); }

  void render(const FrameInput& in, std::vector<Vec3>& out, StageTimes& times) override {
    if (set_.empty()) return;
    const GBuffer& g = in.current;
    const size_t n = g.points.size();
    const int W = g.width, H = g.height;
    initial_.resize(n);
    relevant_.resize(n);
    temporal_.resize(n);
    final_.resize(n);
    const uint64_t seed = in.ctx.seed;
    const SupportTest support = source_.support();

    // 1. Initial candidates (RIS), with the source's per-pixel preparation (e.g. BVH query).
    {
      StageTimer t(times.candidates);
      forEachPixel(W, H, [&](int px, int py) {
        size_t p = size_t(py) * W + px;
        const SurfacePoint& sp = g.points[p];
        Reservoir r;
        relevant_[p] = 0;
        if (sp.valid) {
          auto& scratch = scratch_.local();
          auto local = source_.prepare(sp, scratch);
          relevant_[p] = source_.relevantCount(local);
          Sampler rng(seed, in.frame, p, streamSlot(in.sample, Stream::Candidates));
          StreamingReservoir s;
          const float invM = 1.0f / float(opt_.M);
          // In blocks: draw the candidates and prefetch their emitters (random accesses to the
          // emitter array dominate otherwise), evaluate pHat for the block in SIMD lanes, then
          // stream the weights w_i = pHat / (M p) through the reservoir. Candidate i uses
          // dimensions 2i (emitter, triangle u1) and 2i + 1 (triangle u2, reservoir).
          constexpr uint32_t kBlock = 32;
          LightSample x[kBlock];
          uint64_t h[2 * kBlock];
          uint32_t e[kBlock];
          float uE[kBlock], u1[kBlock], u2[kBlock], uR[kBlock], pmf[kBlock], pHat[kBlock], area[kBlock], w[kBlock];
          for (uint32_t i0 = 0; i0 < opt_.M; i0 += kBlock) {
            const int nb = int(std::min(kBlock, opt_.M - i0));
            rng.nextHashes(h, 2 * nb);
            for (int j = 0; j < nb; ++j) {
              uE[j] = Sampler::first(h[2 * j]), u1[j] = Sampler::second(h[2 * j]);
              u2[j] = Sampler::first(h[2 * j + 1]), uR[j] = Sampler::second(h[2 * j + 1]);
            }
            source_.sampleBlock(local, i0, opt_.M, uE, nb, e, pmf);
            for (int j = 0; j < nb; ++j) __builtin_prefetch(&set_.emitters[e[j]]);
            for (int j = 0; j < nb; ++j) x[j] = {e[j], sampleTriangleUniform(u1[j], u2[j])};
            targetPdfBatch(sp, set_, x, nb, pHat, area);
            for (int j = 0; j < nb; ++j) w[j] = pHat[j] > 0 ? pHat[j] * invM / (pmf[j] / area[j]) : 0.0f;
            s.updateBlock(x, w, pHat, uR, nb);
          }
          r = {s.y, s.contributionWeight(), float(opt_.M)};
          if (opt_.combine.visibility && r.W > 0 && !sampleVisible(tracer_, sp, set_, r.y)) r.W = 0;
        }
        initial_[p] = r;
      });
      source_.recordFrame(relevant_, g.keys);
    }

    // 2. Temporal reuse with reprojection. Biased combinations run 16 pixels at a time in SIMD
    //    lanes (combineBiasedLanes, equal to combineReservoirs); the others pixel by pixel.
    const bool haveHistory = opt_.temporal && in.previous && prevFinal_.size() == n && in.previous->points.size() == n;
    const bool lanes = opt_.combine.weights == ReuseWeights::Biased;
    {
      StageTimer t(times.temporal);
      if (!haveHistory) {
        temporal_ = initial_;
      } else {
        const GBuffer& prev = *in.previous;
        forEachTile(W, H, [&](int x0, int y0, int x1, int y1) {
          LaneQueue queue(lanes_.local(), 2, set_, temporal_);
          for (int py = y0; py < y1; ++py)
            for (int px = x0; px < x1; ++px) {
              size_t p = size_t(py) * W + px;
              const SurfacePoint& sp = g.points[p];
              temporal_[p] = initial_[p];
              if (!sp.valid) continue;
              float qx, qy;
              if (!prev.camera.project(sp.x, qx, qy)) continue;
              int ix = int(std::floor(qx)), iy = int(std::floor(qy));
              if (ix < 0 || iy < 0 || ix >= W || iy >= H) continue;
              size_t pp = size_t(iy) * W + ix;
              float expectedDepth = length(sp.x - prev.camera.origin());
              if (!similar(sp, prev.keys[pp], expectedDepth, opt_)) continue;
              Reservoir history = prevFinal_[pp];
              history.M = std::min(history.M, opt_.cap * initial_[p].M);
              Sampler rng(seed, in.frame, p, streamSlot(in.sample, Stream::Temporal));
              if (lanes) {
                const int l = queue.begin(p, sp, rng);
                queue.lanes.setInput(0, l, initial_[p], true);
                queue.lanes.setInput(1, l, history, true);
                queue.end();
              } else {
                ReuseInput inputs[2] = {{&initial_[p], &sp, relevant_[p]}, {&history, &prev.points[pp], prevRelevant_[pp]}};
                temporal_[p] = combineReservoirs(sp, inputs, 2, set_, tracer_, support, opt_.combine, rng);
              }
            }
          queue.flush();
        });
      }
    }

    // 3. Spatial reuse: read temporal_, write final_ (biased in lanes, as above).
    {
      StageTimer t(times.spatial);
      if (!opt_.spatial || opt_.k == 0) {
        final_ = temporal_;
      } else {
        forEachTile(W, H, [&](int x0, int y0, int x1, int y1) {
          LaneQueue queue(lanes_.local(), opt_.k + 1, set_, final_);
          for (int py = y0; py < y1; ++py)
            for (int px = x0; px < x1; ++px) {
              size_t p = size_t(py) * W + px;
              const SurfacePoint& sp = g.points[p];
              if (!sp.valid) {
                final_[p] = temporal_[p];
                continue;
              }
              Sampler rng(seed, in.frame, p, streamSlot(in.sample, Stream::Spatial));
              Vec2 disc[64];
              sampleDiscRejection(rng, opt_.k, disc);
              ReuseInput inputs[65];
              int count = 0, l = 0;
              if (lanes) {
                l = queue.begin(p, sp, rng);
                queue.lanes.setInput(0, l, temporal_[p], true);
              } else {
                inputs[count++] = {&temporal_[p], &sp, relevant_[p]};
              }
              for (int i = 0; i < opt_.k; ++i) {
                const Vec2 d = disc[i];
                int nx = px + int(std::floor(d.x * opt_.radius + 0.5f)), ny = py + int(std::floor(d.y * opt_.radius + 0.5f));
                // Without branches on the outcome (they mispredict): an out-of-image or centre
                // draw reads the centre's key and is not counted.
                const bool inside = (nx >= 0) & (ny >= 0) & (nx < W) & (ny < H) & !((nx == px) & (ny == py));
                const size_t q = inside ? size_t(ny) * W + nx : p;
                const bool use = inside & similar(sp, g.keys[q], sp.depth, opt_);
                if (lanes) {
                  queue.lanes.setInput(i + 1, l, temporal_[q], use);
                } else {
                  inputs[count] = {&temporal_[q], &g.points[q], relevant_[q]};
                  count += int(use);
                }
              }
              if (lanes)
                queue.end();
              else
                final_[p] = combineReservoirs(sp, inputs, count, set_, tracer_, support, opt_.combine, rng);
            }
          queue.flush();
        });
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
    std::swap(prevFinal_, final_);
    std::swap(prevRelevant_, relevant_);
  }

 private:
  const EmitterSet& set_;
  const RayTracer& tracer_;
  RestirOptions opt_;
  Source source_;
  std::vector<Reservoir> initial_, temporal_, final_, prevFinal_;
  std::vector<uint32_t> relevant_, prevRelevant_;
  tbb::enumerable_thread_specific<typename Source::Scratch> scratch_;
  tbb::enumerable_thread_specific<CombineLanes> lanes_;
};

}  // namespace restir
