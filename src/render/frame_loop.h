// The one frame loop shared by every estimator: per frame and sample, trace primary rays into
// a G-buffer, let the estimator shade, accumulate into the film. Stage times are recorded.
#pragma once
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
#endif

#include "accel/ray_tracer.h"
#include "lights/emitters.h"
#include "render/gbuffer.h"
#include "render/image_io.h"
#include "scene/scene.h"

namespace restir {

/// Milliseconds per stage of one frame (the run JSON's `stages`).
struct StageTimes {
  double primary = 0, candidates = 0, temporal = 0, spatial = 0, shading = 0;
  double update = 0;  // animated scenes: moving the scene and the estimator's light structures
  nlohmann::json toJson() const;
};

class SceneMotion;  // render/scene_motion.h

struct RenderContext {
  const Scene& scene;
  const RayTracer& tracer;
  const EmitterSet& emitters;
  uint64_t seed;
  bool jitter = true;  // `film.jitter`: uniform sub-pixel jitter (box filter); false = pixel centres
  /// Animated scenes: moves scene, tracer and emitters before each frame (runFrames); null
  /// for a static scene.
  SceneMotion* motion = nullptr;
  /// `--aov reflected`: the film gets reflected light only (directly seen emission left out).
  bool reflectedOnly = false;
};

/// What an estimator is told when the scene has moved, before the frame's first sample.
struct SceneChange {
  uint32_t frame;
  float time;
  /// The previous frame's emitters (the same ids; ctx.emitters holds this frame's): temporal
  /// reuse evaluates its history's target with them.
  const EmitterSet& previous;
};

struct FrameInput {
  const RenderContext& ctx;
  uint32_t frame;
  uint32_t sample;
  const GBuffer& current;
  const GBuffer* previous;  // the previous frame's (last) G-buffer, null on frame 0
};

/// An estimator of reflected direct light. render() writes, for every pixel, the estimate of
/// radiance reflected at current's surface point towards the camera (0 for a miss); the loop
/// adds the emitted radiance of directly seen emitters.
class Estimator {
 public:
  virtual ~Estimator() = default;
  virtual void render(const FrameInput& in, std::vector<Vec3>& out, StageTimes& times) = 0;
  /// Samples per pixel per frame this estimator supports (ReSTIR methods: 1).
  virtual int maxSamplesPerFrame() const { return 1 << 30; }
  /// The scene has moved (ctx.emitters now holds this frame's records): update whatever was
  /// built from the emitters. Timed as the frame's `update` stage.
  virtual void sceneChanged(const SceneChange&) {}
  /// Method-specific figures for the run JSON (e.g. bvh_build_ms, influence statistics).
  virtual nlohmann::json stats() const { return nlohmann::json::object(); }
};

/// Accumulated image: per-pixel sums of the per-sample estimates and of their squares.
class Film {
 public:
  Film(int w, int h) : width_(w), height_(h), sum_(size_t(w) * h * 3, 0.0), sumSq_(size_t(w) * h * 3, 0.0) {}
  /// Adds one sample, reflected + emitted per pixel (reflected alone where emitted is null),
  /// and leaves `reflected` zero for the next one: a single pass over the arrays.
  void add(std::vector<Vec3>& reflected, const std::vector<Vec3>* emitted);
  /// Forgets everything accumulated so far.
  void clear();
  Image mean() const;
  /// Per-pixel variance of the mean, treating the samples as independent.
  Image varianceOfMean() const;
  uint64_t count() const { return count_; }
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  uint64_t count_ = 0;
  std::vector<double> sum_, sumSq_;
};

struct FrameReport {
  uint32_t frame;  // 0-based
  double ms;       // wall time of the frame (all its samples)
  StageTimes stages;
  const Film& film;  // accumulation up to and including this frame
};

/// The frame loop, one frame per step(): poses an animated scene, traces the primary rays into
/// the current G-buffer (the last one kept as the previous), lets the estimator shade each
/// sample, and adds it to the film. `restir render`, the reference, the benchmark and the Python
/// API (cli/renderer.h) all step this one loop.
class FrameLoop {
 public:
  FrameLoop(const RenderContext& ctx, Estimator& estimator, uint32_t spp)
      : ctx_(ctx), estimator_(estimator), spp_(spp) {}
  /// Renders the next frame (0, 1, ...) seen through `camera` and adds its samples to `film`.
  /// With ctx.motion, the scene is first posed at the frame's time and, where it moved, the film
  /// starts over. With `frameImage`, it is set to this frame's own image (mean of its samples).
  FrameReport step(const Camera& camera, Film& film, std::vector<Vec3>* frameImage = nullptr);
  /// Frames rendered so far.
  uint32_t frames() const { return frame_; }

 private:
  const RenderContext& ctx_;
  Estimator& estimator_;
  uint32_t spp_;
  uint32_t frame_ = 0;
  GBuffer current_, previous_;
  std::vector<Vec3> out_;
};

/// Runs frames 0..frames-1 with `spp` samples each (a FrameLoop stepped `frames` times). Camera of frame f:
/// cameraAt(f). With ctx.motion, each frame first poses the scene (Estimator::sceneChanged) and, where it moved, the
/// film starts over: it then holds this frame's samples only. onFrame is called after each frame; returning false stops
/// the loop early.
void runFrames(const RenderContext& ctx, Estimator& estimator, uint32_t frames, uint32_t spp,
               const std::function<Camera(uint32_t)>& cameraAt, Film& film,
               const std::function<bool(const FrameReport&)>& onFrame);

double msBetween(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b);

/// Times a block into a StageTimes field.
class StageTimer {
 public:
  explicit StageTimer(double& into) : into_(into), t0_(std::chrono::steady_clock::now()) {}
  ~StageTimer() { into_ += msBetween(t0_, std::chrono::steady_clock::now()); }

 private:
  double& into_;
  std::chrono::steady_clock::time_point t0_;
};

/// A cycle count for timing short spells of work: the time-stamp counter on x86 (a few cycles
/// to read), else steady_clock's nanoseconds.
inline uint64_t cycleCount() {
#if defined(__x86_64__) || defined(__i386__)
  return __rdtsc();
#else
  return uint64_t(std::chrono::steady_clock::now().time_since_epoch().count());
#endif
}

/// Times a parallel stage with a step inside its loop (run in short spells on every thread):
/// made before the loop; finish() after it, given the spells' cycleCount() differences summed
/// over the threads, gives the step its share of the threads' time (all `threads` threads
/// busy through the loop) and the stage the rest.
class SplitStageTimer {
 public:
  SplitStageTimer() : t0_(std::chrono::steady_clock::now()), c0_(cycleCount()) {}
  void finish(uint64_t stepCycles, int threads, double& stage, double& step) const {
    const double ms = msBetween(t0_, std::chrono::steady_clock::now());
    const double threadCycles = double(cycleCount() - c0_) * double(threads);
    const double stepMs = threadCycles > 0 ? std::min(ms, ms * double(stepCycles) / threadCycles) : 0.0;
    stage += ms - stepMs;
    step += stepMs;
  }

 private:
  std::chrono::steady_clock::time_point t0_;
  uint64_t c0_;
};

}  // namespace restir
