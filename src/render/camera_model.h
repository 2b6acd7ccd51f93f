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
  bool project(Vec3 p, float& px, float& py) const;
  Vec3 origin() const { return pos_; }
  int width() const { return w_; }
  int height() const { return h_; }

 private:
  Vec3 pos_, fwd_, right_, up_;
  float tanHalf_ = 1, aspect_ = 1;
  int w_ = 1, h_ = 1;
};

}  // namespace restir
