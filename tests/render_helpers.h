// Renders a scene in-process with any estimator, for statistical tests.
#pragma once
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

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

/// The `target.channels` of method keys `sets` (a key of the emitters, which a session sets).
inline TargetChannels targetOfSets(const std::vector<std::string>& sets) {
  Params p;
  for (const auto& s : sets)
    if (s.rfind("target.", 0) == 0) p.setFromString(s);
  return targetChannels(p);
}

/// Renders `method` on `scene` (its camera, orbiting when asked) as the CLI does; where the
/// keys ask for another `target.channels` than the emitters', with a copy of them that has it.
inline Rendered renderWith(const Scene& scene, const RayTracer& tracer, const EmitterSet& emitters,
                           const std::string& method, const RenderSpec& spec) {
  Params params;
  for (const auto& s : spec.sets) params.setFromString(s);
  std::optional<EmitterSet> own;
  if (const TargetChannels target = targetChannels(params); target != emitters.target) {
    if (spec.motion) throw std::logic_error("renderWith: a moving scene's emitters must have the target already");
    own.emplace(scene);
    own->target = target;
  }
  RenderContext ctx{scene, tracer, own ? *own : emitters, spec.seed, spec.jitter, spec.motion};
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
