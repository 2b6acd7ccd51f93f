// Renders a scene in-process with any estimator, for statistical tests.
#pragma once
#include "accel/ray_tracer.h"
#include "estimators/estimators.h"
#include "lights/emitters.h"
#include "render/frame_loop.h"
#include "render/scene_motion.h"

namespace restir::test {

struct Rendered {
  Image mean, varianceOfMean;
};

struct RenderSpec {
  uint32_t frames = 1;
  uint32_t spp = 1;
  uint64_t seed = 1;
  std::vector<std::string> sets;  // method --set keys
  float orbitDegPerFrame = 0;     // camera motion about the target
  bool lastFrameOnly = false;     // keep only the last frame's image
  bool jitter = true;
  SceneMotion* motion = nullptr;    // an animated scene's motion (over the scene, tracer and emitters given)
  nlohmann::json* stats = nullptr;  // where given: the estimator's stats() after the frames
};

/// Camera of frame f orbiting the scene camera's target.
inline Camera orbitCamera(const Camera& c0, float degPerFrame, uint32_t f) {
  Camera c = c0;
  c.position = c.target + Affine::rotate(c.up, degPerFrame * float(f)).vector(c.position - c.target);
  return c;
}

/// Renders `method` on `scene` (its camera, orbiting when asked) as the CLI does.
inline Rendered renderWith(const Scene& scene, const RayTracer& tracer, const EmitterSet& emitters,
                           const std::string& method, const RenderSpec& spec) {
  RenderContext ctx{scene, tracer, emitters, spec.seed, spec.jitter, spec.motion};
  Params params;
  for (const auto& s : spec.sets) params.setFromString(s);
  std::unique_ptr<Estimator> est =
      method == "reference" ? makeReference(ctx, params) : makeEstimator(method, ctx, params);
  params.checkAllUsed();
  Film film(scene.camera.width, scene.camera.height);
  runFrames(
      ctx, *est, spec.frames, spec.spp, [&](uint32_t f) { return orbitCamera(scene.camera, spec.orbitDegPerFrame, f); },
      film,
      [&](const FrameReport& r) {
        if (spec.lastFrameOnly && r.frame + 1 < spec.frames) film.clear();
        return true;
      });
  if (spec.stats) *spec.stats = est->stats();
  return {film.mean(), film.varianceOfMean()};
}

inline Rendered renderWith(const Scene& scene, const std::string& method, uint32_t frames, uint32_t spp, uint64_t seed,
                           std::vector<std::string> sets = {}) {
  RayTracer tracer(scene);
  EmitterSet emitters(scene);
  RenderSpec spec;
  spec.frames = frames;
  spec.spp = spp;
  spec.seed = seed;
  spec.sets = std::move(sets);
  return renderWith(scene, tracer, emitters, method, spec);
}

}  // namespace restir::test
