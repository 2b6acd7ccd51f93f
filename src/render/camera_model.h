// Pinhole projection for a Camera: pixel -> ray and world point -> pixel (for reprojection).
#pragma once
#include "core/math.h"
#include "scene/scene.h"

namespace restir {

class CameraModel {
 public:
  CameraModel() = default;
  explicit CameraModel(const Camera& c);
  /// Unit direction through image position (px, py) in pixels; (0,0) = top-left corner.
  Vec3 direction(float px, float py) const;
  /// Continuous pixel position of world point p; false when p is behind the camera.
  bool project(Vec3 p, float& px, float& py) const {
    bool inFront;
    projectLane(p, px, py, inFront);
    return inFront;
  }
  /// project() without its branch, for loops over lanes (pixels side by side): the same operations, with
  /// inFront = false (and positions not to be used) where p is behind the camera.
  void projectLane(Vec3 p, float& px, float& py, bool& inFront) const {
    const Vec3 d = p - pos_;
    const float z = dot(d, fwd_);
    inFront = !(z <= 0);  // as project() tests it (NaN: in front)
    const float sx = dot(d, right_) / (z * tanHalf_ * aspect_);
    const float sy = dot(d, up_) / (z * tanHalf_);
    px = (sx + 1.0f) * 0.5f * float(w_);
    py = (1.0f - sy) * 0.5f * float(h_);
  }
  Vec3 origin() const { return pos_; }
  /// The camera's frame and field of view, for code that runs projectLane's operations in SIMD
  /// lanes itself.
  Vec3 forward() const { return fwd_; }
  Vec3 right() const { return right_; }
  Vec3 up() const { return up_; }
  float tanHalf() const { return tanHalf_; }
  float aspect() const { return aspect_; }
  int width() const { return w_; }
  int height() const { return h_; }

 private:
  Vec3 pos_, fwd_, right_, up_;
  float tanHalf_ = 1, aspect_ = 1;
  int w_ = 1, h_ = 1;
};

}  // namespace restir
