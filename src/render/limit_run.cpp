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
  forEachPixel(W, H, [&](int px, int py) {
    size_t p = size_t(py) * W + px;
    Vec3 dir = cam.direction(float(px) + 0.5f, float(py) + 0.5f);
    Hit h = ctx.tracer.intersect(cam.origin(), dir);
    if (!h.valid() || n == 0) return;
    SurfacePoint sp = surfaceAt(ctx.scene, h.prim, h.u, h.v, cam.origin(), dir, h.t);
    if (!sp.valid) return;
    // Per-pixel counts: floor or ceil of the mean, alternating by pixel so the totals match.
    auto count = [&](double mean) { return int(mean) + ((double(p % 1024) / 1024.0) < mean - std::floor(mean) ? 1 : 0); };
    float acc = 0;
    int T = count(targetPerPixel), S = count(shadowPerPixel), C = count(closestPerPixel);
    // Target evaluations in batches, as the candidate loops run them, on emitters spread at
    // random over the array (a multiplicative hash scaled to [0, n)).
    LightSample y[kTargetBatch];
    float pHat[kTargetBatch];
    for (int i0 = 0; i0 < T; i0 += kTargetBatch) {
      const int nb = std::min(kTargetBatch, T - i0);
      for (int j = 0; j < nb; ++j) {
        uint32_t h = uint32_t(p * 7919u + uint32_t(i0 + j)) * 2654435761u;
        y[j] = {uint32_t((uint64_t(h) * n) >> 32), {0.25f, 0.25f}};
      }
      targetPdfBatch(sp, set, y, nb, pHat);
      for (int j = 0; j < nb; ++j) acc += pHat[j];
    }
    for (int i = 0; i < S; ++i) {
      const Emitter& e = set.emitters[(p * 104729u + i) % n];
      acc += ctx.tracer.visible(sp.x, sp.n, e.point({0.3f, 0.3f}), e.n) ? 1.0f : 0.0f;
    }
    for (int i = 0; i < C; ++i) acc += ctx.tracer.intersect(sp.x + sp.n * ctx.tracer.epsilon(), sp.n).t;
    sink[p] = acc;
  });
  return msBetween(t0, std::chrono::steady_clock::now());
}

}  // namespace restir
