#include "render/camera_model.h"

namespace restir {

CameraModel::CameraModel(const Camera& c) : pos_(c.position), w_(c.width), h_(c.height) {
  fwd_ = normalize(c.target - c.position);
  right_ = normalize(cross(fwd_, c.up));
  up_ = cross(right_, fwd_);
  tanHalf_ = std::tan(0.5f * c.fovYDeg * kPi / 180.0f);
  aspect_ = float(c.width) / float(c.height);
}

Vec3 CameraModel::direction(float px, float py) const {
  float sx = (2.0f * px / float(w_) - 1.0f) * tanHalf_ * aspect_;
  float sy = (1.0f - 2.0f * py / float(h_)) * tanHalf_;
  return normalize(fwd_ + right_ * sx + up_ * sy);
}

}  // namespace restir
