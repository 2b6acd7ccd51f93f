#include "scene/animation.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "scene/scene.h"

namespace restir {

Quat Quat::axisAngle(Vec3 axis, float deg) {
  const Vec3 u = normalize(axis);
  const float h = 0.5f * deg * kPi / 180.0f, s = std::sin(h);
  return {std::cos(h), u.x * s, u.y * s, u.z * s};
}

Affine Quat::matrix() const {
  Affine a;
  a.m[0][0] = 1 - 2 * (y * y + z * z);
  a.m[0][1] = 2 * (x * y - w * z);
  a.m[0][2] = 2 * (x * z + w * y);
  a.m[1][0] = 2 * (x * y + w * z);
  a.m[1][1] = 1 - 2 * (x * x + z * z);
  a.m[1][2] = 2 * (y * z - w * x);
  a.m[2][0] = 2 * (x * z - w * y);
  a.m[2][1] = 2 * (y * z + w * x);
  a.m[2][2] = 1 - 2 * (x * x + y * y);
  return a;
}

Quat slerp(Quat a, Quat b, float s) {
  double d = double(a.w) * b.w + double(a.x) * b.x + double(a.y) * b.y + double(a.z) * b.z;
  if (d < 0) b = {-b.w, -b.x, -b.y, -b.z}, d = -d;  // the shorter arc
  double ka, kb;
  if (d > 0.9995) {  // nearly equal: linear, then normalized
    ka = 1 - s, kb = s;
  } else {
    const double theta = std::acos(std::min(d, 1.0)), sin = std::sin(theta);
    ka = std::sin((1 - s) * theta) / sin, kb = std::sin(s * theta) / sin;
  }
  double w = ka * a.w + kb * b.w, x = ka * a.x + kb * b.x, y = ka * a.y + kb * b.y, z = ka * a.z + kb * b.z;
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  return {float(w / n), float(x / n), float(y / n), float(z / n)};
}

namespace {
Affine trs(Vec3 t, Quat r, Vec3 s) { return Affine::translate(t) * r.matrix() * Affine::scale(s); }
Vec3 lerp(Vec3 a, Vec3 b, float s) { return a + (b - a) * s; }
}  // namespace

Affine Animation::at(float time) const {
  // 1. The keys around `time` (held before the first and after the last).
  if (keys.size() == 1 || time <= keys.front().time)
    return parent * trs(keys.front().translation, keys.front().rotation, keys.front().scale);
  if (time >= keys.back().time) return parent * trs(keys.back().translation, keys.back().rotation, keys.back().scale);
  const auto next = std::upper_bound(keys.begin(), keys.end(), time,
                                     [](float t, const Keyframe& k) { return t < k.time; });
  const Keyframe &k1 = *next, &k0 = *(next - 1);
  if (interpolation == Interpolation::Step) return parent * trs(k0.translation, k0.rotation, k0.scale);
  // 2. Linear: translation and scale by lerp, rotation by slerp.
  const float s = (time - k0.time) / (k1.time - k0.time);
  return parent * trs(lerp(k0.translation, k1.translation, s), slerp(k0.rotation, k1.rotation, s),
                      lerp(k0.scale, k1.scale, s));
}

void Animation::stretchBounds(float& lo, float& hi) const {
  // The parent's singular values: at most its Frobenius norm, at least |det| / norm^2.
  double f = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) f += double(parent.m[i][j]) * parent.m[i][j];
  const double pHi = std::sqrt(f), pLo = std::fabs(double(parent.determinant())) / std::max(f, 1e-300);
  // Interpolated scales stay between the keys' smallest and largest components.
  double sLo = 1e300, sHi = 0;
  for (const Keyframe& k : keys)
    for (int a = 0; a < 3; ++a) sLo = std::min(sLo, double(k.scale[a])), sHi = std::max(sHi, double(k.scale[a]));
  lo = float(pLo * sLo * (1 - 1e-5));
  hi = float(pHi * sHi * (1 + 1e-5));
}

void validateKeyframes(const std::vector<Keyframe>& keys, const std::string& where) {
  if (keys.empty()) throw InputError(where + ": needs at least one keyframe");
  for (size_t i = 0; i < keys.size(); ++i) {
    const Keyframe& k = keys[i];
    const std::string at = where + "[" + std::to_string(i) + "]";
    if (!std::isfinite(k.time) || !isFinite(k.scale) || !isFinite(k.translation) ||
        !std::isfinite(k.rotation.w + k.rotation.x + k.rotation.y + k.rotation.z))
      throw InputError(at + ": not finite");
    if (!(k.scale.x > 0 && k.scale.y > 0 && k.scale.z > 0)) throw InputError(at + ".scale: must be positive");
    if (i > 0 && !(k.time > keys[i - 1].time))
      throw InputError(at + ".time: keyframe times must increase (" + std::to_string(keys[i - 1].time) + " then " +
                       std::to_string(k.time) + ")");
  }
}

void poseScene(Scene& scene, float time) {
  for (Animation& a : scene.animations) {
    a.current = a.at(time);
    for (uint32_t i = 0; i < a.vertexCount; ++i) scene.positions[a.firstVertex + i] = a.current.point(a.local[i]);
  }
}

}  // namespace restir
