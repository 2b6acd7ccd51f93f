// Renders a scene in-process with any estimator, for statistical tests.
#pragma once
#include "accel/ray_tracer.h"
#include "estimators/estimators.h"
#include "lights/emitters.h"
#include "render/frame_loop.h"

namespace restir::test {

struct Rendered {
  Image mean, varianceOfMean;
};

/// frames x spp samples of `method` (params as --set keys) on `scene` with its camera.
inline Rendered renderWith(const Scene& scene, const std::string& method, uint32_t frames, uint32_t spp,
                           uint64_t seed, std::vector<std::string> sets = {}) {
  RayTracer tracer(scene);
  EmitterSet emitters(scene);
  RenderContext ctx{scene, tracer, emitters, seed};
  Params params;
  for (const auto& s : sets) params.setFromString(s);
  std::unique_ptr<Estimator> est = method == "reference" ? makeReference(ctx, params) : makeEstimator(method, ctx, params);
  params.checkAllUsed();
  Film film(scene.camera.width, scene.camera.height);
  runFrames(ctx, *est, frames, spp, [&](uint32_t) { return scene.camera; }, film, [](const FrameReport&) { return true; });
  return {film.mean(), film.varianceOfMean()};
}

}  // namespace restir::test
