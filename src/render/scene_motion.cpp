#include "render/scene_motion.h"

#include <chrono>

namespace restir {

SceneMotion::SceneMotion(Scene& scene, RayTracer& tracer, EmitterSet& emitters, double fps, double time0)
    : scene_(scene), tracer_(tracer), emitters_(emitters), previous_(emitters), fps_(fps), time0_(time0) {
  posed_ = time(0);
  poseScene(scene_, posed_);
  tracer_.update(scene_);
  emitters_.refresh(scene_);
  previous_ = emitters_;
}

bool SceneMotion::pose(uint32_t frame) {
  const float t = time(frame);
  if (t == posed_) return false;
  posed_ = t;
  auto t0 = std::chrono::steady_clock::now();
  poseScene(scene_, t);
  auto t1 = std::chrono::steady_clock::now();
  tracer_.update(scene_);
  auto t2 = std::chrono::steady_clock::now();
  std::swap(previous_.emitters, emitters_.emitters);  // previous_ has the same ids and emission
  emitters_.emitters = previous_.emitters;
  emitters_.refresh(scene_);
  auto t3 = std::chrono::steady_clock::now();
  auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  timings_.push_back({ms(t0, t1), ms(t1, t2), ms(t2, t3)});
  return true;
}

}  // namespace restir
