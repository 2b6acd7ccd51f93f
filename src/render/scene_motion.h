// Moves an animated scene from frame to frame: the vertices (poseScene), the tracer's
// instances and the emitters' world-space records, the previous frame's records kept for
// temporal reuse. Emitter ids never change. A static scene has no SceneMotion.
#pragma once
#include <cstdint>
#include <vector>

#include "accel/ray_tracer.h"
#include "lights/emitters.h"
#include "scene/scene.h"

namespace restir {

class SceneMotion {
 public:
  /// Frame f is at time time0 + f / fps (seconds); the scene is posed at frame 0's time.
  SceneMotion(Scene& scene, RayTracer& tracer, EmitterSet& emitters, double fps, double time0);
  float time(uint32_t frame) const { return float(time0_ + double(frame) / fps_); }
  /// Poses frame `frame`: the vertices, the tracer, the emitters (the old records into
  /// previous()). False, and nothing done, when the scene is already at that frame's time.
  bool pose(uint32_t frame);
  /// The emitters of the pose before the current one (the current ones before the first move).
  const EmitterSet& previous() const { return previous_; }
  double fps() const { return fps_; }
  /// Milliseconds of each pose() that moved the scene: the vertices, the tracer, the emitters.
  struct Timing {
    double vertices, tracer, emitters;
  };
  const std::vector<Timing>& timings() const { return timings_; }

 private:
  Scene& scene_;
  RayTracer& tracer_;
  EmitterSet& emitters_;
  EmitterSet previous_;
  double fps_, time0_;
  float posed_;
  std::vector<Timing> timings_;
};

}  // namespace restir
