#include "render/scene_motion.h"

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
  poseScene(scene_, t);
  tracer_.update(scene_);
  std::swap(previous_.emitters, emitters_.emitters);  // previous_ has the same ids and emission
  emitters_.emitters = previous_.emitters;
  emitters_.refresh(scene_);
  return true;
}

}  // namespace restir
