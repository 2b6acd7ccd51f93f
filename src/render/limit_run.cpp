#include "render/limit_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "estimators/resampling.h"
#include "render/parallel.h"

namespace restir {

namespace {
/// Traces the primary rays of block [x0, x1) x [y0, y1) in one Embree packet and calls
/// visit(p, sp) for each surface pixel p, sp its surface point.
template <class Visit>
void tracePrimaryBlock(const RenderContext& ctx, const CameraModel& cam, int W, int x0, int y0, int x1, int y1,
                       Visit&& visit) {
  Vec3 dir[16];
  Hit hit[16];
  size_t pixel[16];
  int count = 0;
  for (int py = y0; py < y1; ++py)
    for (int px = x0; px < x1; ++px) {
      pixel[count] = size_t(py) * W + px;
      dir[count++] = cam.direction(float(px) + 0.5f, float(py) + 0.5f);
    }
  ctx.tracer.intersect16(cam.origin(), dir, count, hit);
  for (int k = 0; k < count; ++k) {
    const Hit& h = hit[k];
    if (!h.valid()) continue;
    const SurfacePoint sp = surfaceAt(ctx.scene, h.prim, h.u, h.v, cam.origin(), dir[k], h.t);
    if (sp.valid) visit(pixel[k], sp);
  }
}
}  // namespace

LimitRun::LimitRun(const RenderContext& ctx, const Camera& camera)
    : ctx_(ctx),
      camera_(camera),
      rank_(size_t(camera.width) * camera.height, 0),
      shares_(rank_.size()),
      sink_(size_t((camera.width + 3) / 4) * size_t((camera.height + 3) / 4), 0.0f) {
  // 1. Mark the surface pixels (in parallel), 2. rank them in pixel order.
  const int W = camera.width, H = camera.height;
  CameraModel cam(camera);
  std::vector<uint8_t> surface(rank_.size(), 0);
  forEachBlock(W, H, [&](int x0, int y0, int x1, int y1) {
    tracePrimaryBlock(ctx, cam, W, x0, y0, x1, y1, [&](size_t p, const SurfacePoint&) { surface[p] = 1; });
  });
  for (size_t p = 0; p < rank_.size(); ++p) {
    rank_[p] = uint32_t(surface_);
    surface_ += surface[p];
  }
}

double LimitRun::run(const WorkCounters& perFrame) {
  const int W = camera_.width, H = camera_.height;
  const uint64_t pixels = uint64_t(W) * uint64_t(H);
  const EmitterSet& set = ctx_.emitters;
  const uint32_t n = uint32_t(set.size());
  // 1. Each surface pixel's shares of the closest-hit rays beyond the primary ray, the shadow
  //    rays and the targets (untimed).
  const double N = double(std::max<uint64_t>(surface_, 1));
  const double mC = double(perFrame.closestRays > pixels ? perFrame.closestRays - pixels : 0) / N;
  const double mS = double(perFrame.shadowRays) / N, mT = double(perFrame.targetEvals) / N;
  parallelFor(tbb::blocked_range<size_t>(0, rank_.size(), 4096), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t p = range.begin(); p < range.end(); ++p) {
      const double r = double(rank_[p]);
      auto share = [&](double m) { return uint32_t(std::floor((r + 1.0) * m) - std::floor(r * m)); };
      shares_[p] = {share(mT), share(mS), share(mC)};
    }
  });
  CameraModel cam(camera_);
  const int blocksPerRow = (W + 3) / 4;
  auto t0 = std::chrono::steady_clock::now();
  // Each query in its fastest form: camera and shadow rays in 4 x 4 packets, targets in batches.
  forEachBlock(W, H, [&](int x0, int y0, int x1, int y1) {
    Vec3 sx[16], sn[16], ey[16], en[16];
    bool vis[16];
    int shadows = 0;
    float acc = 0;
    // Target batches in structure-of-arrays form, as the candidate loops pass them.
    uint32_t emitter[kTargetBatch];
    float bx[kTargetBatch], by[kTargetBatch], pHat[kTargetBatch];
    std::fill_n(bx, kTargetBatch, 0.25f), std::fill_n(by, kTargetBatch, 0.25f);
    auto flushShadows = [&] {
      ctx_.tracer.visible16(sx, sn, ey, en, shadows, vis);
      for (int i = 0; i < shadows; ++i) acc += vis[i] ? 1.0f : 0.0f;
      shadows = 0;
    };
    tracePrimaryBlock(ctx_, cam, W, x0, y0, x1, y1, [&](size_t p, const SurfacePoint& sp) {
      if (n == 0) return;
      const int T = int(shares_[p].targets), S = int(shares_[p].shadows), C = int(shares_[p].closest);
      // Target evaluations in batches, as the candidate loops run them, on emitters spread at
      // random over the array (a multiplicative hash scaled to [0, n)), their records
      // prefetched as the candidate loop prefetches them.
      for (int i0 = 0; i0 < T; i0 += kTargetBatch) {
        const int nb = std::min(kTargetBatch, T - i0);
        for (int j = 0; j < nb; ++j) {
          uint32_t hash = uint32_t(p * 7919u + uint32_t(i0 + j)) * 2654435761u;
          emitter[j] = uint32_t((uint64_t(hash) * n) >> 32);
          __builtin_prefetch(&set.emitters[emitter[j]]);
        }
        targetPdfBatch(sp, set, emitter, bx, by, nb, pHat);
        for (int j = 0; j < nb; ++j) acc += pHat[j];
      }
      for (int i = 0; i < S; ++i) {
        const Emitter& e = set.emitters[(p * 104729u + i) % n];
        sx[shadows] = sp.x, sn[shadows] = sp.n, ey[shadows] = e.point({0.3f, 0.3f}), en[shadows++] = e.n;
        if (shadows == 16) flushShadows();
      }
      for (int i = 0; i < C; ++i) acc += ctx_.tracer.intersect(sp.x + sp.n * ctx_.tracer.epsilon(), sp.n).t;
    });
    if (shadows > 0) flushShadows();
    sink_[size_t(y0 / 4) * blocksPerRow + x0 / 4] = acc;
  });
  return msBetween(t0, std::chrono::steady_clock::now());
}

}  // namespace restir
