#include "render/limit_run.h"

#include <algorithm>
#include <chrono>

#include "estimators/resampling.h"
#include "render/parallel.h"

namespace restir {

double limitFrameMs(const RenderContext& ctx, const Camera& camera, const WorkCounters& perFrame) {
  const int W = camera.width, H = camera.height;
  const double pixels = double(W) * H;
  const double closestPerPixel = std::max(0.0, double(perFrame.closestRays) / pixels - 1.0);  // beyond primary
  const double shadowPerPixel = double(perFrame.shadowRays) / pixels;
  const double targetPerPixel = double(perFrame.targetEvals) / pixels;
  const EmitterSet& set = ctx.emitters;
  const uint32_t n = uint32_t(set.size());
  CameraModel cam(camera);
  std::vector<float> sink(size_t(W) * H);
  auto t0 = std::chrono::steady_clock::now();
  // Each query in its fastest form: camera and shadow rays in 4 x 4 packets, targets in batches.
  forEachBlock(W, H, [&](int x0, int y0, int x1, int y1) {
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
    if (n == 0) return;
    Vec3 sx[16], sn[16], ey[16], en[16];
    bool vis[16];
    int shadows = 0;
    float acc = 0;
    auto flushShadows = [&] {
      ctx.tracer.visible16(sx, sn, ey, en, shadows, vis);
      for (int i = 0; i < shadows; ++i) acc += vis[i] ? 1.0f : 0.0f;
      shadows = 0;
    };
    for (int k = 0; k < count; ++k) {
      const size_t p = pixel[k];
      const Hit& h = hit[k];
      if (!h.valid()) continue;
      SurfacePoint sp = surfaceAt(ctx.scene, h.prim, h.u, h.v, cam.origin(), dir[k], h.t);
      if (!sp.valid) continue;
      // Per-pixel counts: floor or ceil of the mean, alternating by pixel so the totals match.
      auto mean = [&](double m) { return int(m) + ((double(p % 1024) / 1024.0) < m - std::floor(m) ? 1 : 0); };
      int T = mean(targetPerPixel), S = mean(shadowPerPixel), C = mean(closestPerPixel);
      // Target evaluations in batches, as the candidate loops run them, on emitters spread at
      // random over the array (a multiplicative hash scaled to [0, n)), their records
      // prefetched as the candidate loop prefetches them.
      LightSample y[kTargetBatch];
      float pHat[kTargetBatch];
      for (int i0 = 0; i0 < T; i0 += kTargetBatch) {
        const int nb = std::min(kTargetBatch, T - i0);
        for (int j = 0; j < nb; ++j) {
          uint32_t hash = uint32_t(p * 7919u + uint32_t(i0 + j)) * 2654435761u;
          y[j] = {uint32_t((uint64_t(hash) * n) >> 32), {0.25f, 0.25f}};
          __builtin_prefetch(&set.emitters[y[j].emitter]);
        }
        targetPdfBatch(sp, set, y, nb, pHat);
        for (int j = 0; j < nb; ++j) acc += pHat[j];
      }
      for (int i = 0; i < S; ++i) {
        const Emitter& e = set.emitters[(p * 104729u + i) % n];
        sx[shadows] = sp.x, sn[shadows] = sp.n, ey[shadows] = e.point({0.3f, 0.3f}), en[shadows++] = e.n;
        if (shadows == 16) flushShadows();
      }
      for (int i = 0; i < C; ++i) acc += ctx.tracer.intersect(sp.x + sp.n * ctx.tracer.epsilon(), sp.n).t;
    }
    if (shadows > 0) flushShadows();
    sink[pixel[0]] = acc;
  });
  return msBetween(t0, std::chrono::steady_clock::now());
}

}  // namespace restir
