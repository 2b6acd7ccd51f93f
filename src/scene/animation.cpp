#include "scene/animation.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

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
  // 1. The keys around `time` (held before the first and after the last, or wrapped).
  if (loop && keys.size() > 1) {
    const double t0 = keys.front().time, period = double(keys.back().time) - t0;
    double w = std::fmod(double(time) - t0, period);
    time = float(t0 + (w < 0 ? w + period : w));
  }
  if (keys.size() == 1 || time <= keys.front().time)
    return parent * trs(keys.front().translation, keys.front().rotation, keys.front().scale);
  if (time >= keys.back().time) return parent * trs(keys.back().translation, keys.back().rotation, keys.back().scale);
  const auto next =
      std::upper_bound(keys.begin(), keys.end(), time, [](float t, const Keyframe& k) { return t < k.time; });
  const Keyframe &k1 = *next, &k0 = *(next - 1);
  if (interpolation == Interpolation::Step) return parent * trs(k0.translation, k0.rotation, k0.scale);
  // 2. Linear: translation and scale by lerp, rotation by slerp.
  const float s = (time - k0.time) / (k1.time - k0.time);
  return parent *
         trs(lerp(k0.translation, k1.translation, s), slerp(k0.rotation, k1.rotation, s), lerp(k0.scale, k1.scale, s));
}

void Animation::stretchBounds(float& lo, float& hi) const {
  // The parent's singular values: square roots of the eigenvalues of P^T P (symmetric 3 x 3,
  // by the trigonometric formula), and the keys' scale components bound S's; R has 1s.
  double M[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      M[i][j] = 0;
      for (int k = 0; k < 3; ++k) M[i][j] += double(parent.m[k][i]) * parent.m[k][j];
    }
  const double off = M[0][1] * M[0][1] + M[0][2] * M[0][2] + M[1][2] * M[1][2];
  const double q = (M[0][0] + M[1][1] + M[2][2]) / 3;
  const double p2 =
      (M[0][0] - q) * (M[0][0] - q) + (M[1][1] - q) * (M[1][1] - q) + (M[2][2] - q) * (M[2][2] - q) + 2 * off;
  double eHi = q, eLo = q;
  if (p2 > 1e-30 * q * q) {
    const double p = std::sqrt(p2 / 6);
    double B[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) B[i][j] = (M[i][j] - (i == j ? q : 0)) / p;
    const double det = B[0][0] * (B[1][1] * B[2][2] - B[1][2] * B[2][1]) -
                       B[0][1] * (B[1][0] * B[2][2] - B[1][2] * B[2][0]) +
                       B[0][2] * (B[1][0] * B[2][1] - B[1][1] * B[2][0]);
    const double phi = std::acos(std::clamp(det / 2, -1.0, 1.0)) / 3;
    eHi = q + 2 * p * std::cos(phi);
    eLo = q + 2 * p * std::cos(phi + 2 * kPi / 3);
  }
  const double pHi = std::sqrt(std::max(eHi, 0.0)), pLo = std::sqrt(std::max(eLo, 0.0));
  // Interpolated scales stay between the keys' smallest and largest components.
  double sLo = 1e300, sHi = 0;
  for (const Keyframe& k : keys)
    for (int a = 0; a < 3; ++a) sLo = std::min(sLo, double(k.scale[a])), sHi = std::max(sHi, double(k.scale[a]));
  lo = float(pLo * sLo * (1 - 1e-4));
  hi = float(pHi * sHi * (1 + 1e-4));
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

void animateGroups(Scene& s, const std::vector<int32_t>& group, std::vector<Animation> motions,
                   const std::vector<Vec3>& pivots) {
  // 1. Triangles in group order (static first), each keeping its order within its group.
  const size_t G = motions.size();
  std::vector<std::vector<uint32_t>> members(G + 1);
  for (uint32_t t = 0; t < s.triangles.size(); ++t) members[size_t(group[t] + 1)].push_back(t);
  // 2. Vertices in first-use order of the new triangle order, so each group's are contiguous.
  std::vector<uint32_t> newIndex(s.positions.size(), UINT32_MAX);
  std::vector<int32_t> vertexGroup(s.positions.size(), -2);
  std::vector<Vec3> positions;
  std::vector<Vec2> uvs;
  std::vector<Triangle> triangles;
  positions.reserve(s.positions.size()), triangles.reserve(s.triangles.size());
  for (size_t g = 0; g <= G; ++g) {
    const uint32_t firstVertex = uint32_t(positions.size()), firstTriangle = uint32_t(triangles.size());
    for (uint32_t t : members[g]) {
      Triangle tri = s.triangles[t];
      for (uint32_t& v : tri.v) {
        if (vertexGroup[v] != -2 && vertexGroup[v] != int32_t(g) - 1)
          throw std::logic_error("animateGroups: a vertex is shared between groups");
        if (newIndex[v] == UINT32_MAX) {
          newIndex[v] = uint32_t(positions.size()), vertexGroup[v] = int32_t(g) - 1;
          positions.push_back(s.positions[v]);
          if (!s.uvs.empty()) uvs.push_back(s.uvs[v]);
        }
        v = newIndex[v];
      }
      triangles.push_back(tri);
    }
    if (g == 0) continue;
    Animation& a = motions[g - 1];
    a.firstVertex = firstVertex, a.vertexCount = uint32_t(positions.size()) - firstVertex;
    a.firstTriangle = firstTriangle, a.triangleCount = uint32_t(triangles.size()) - firstTriangle;
    a.parent = Affine::translate(pivots[g - 1]);
    a.local.clear();
    for (uint32_t v = firstVertex; v < positions.size(); ++v) a.local.push_back(positions[v] - pivots[g - 1]);
  }
  s.positions = std::move(positions), s.uvs = std::move(uvs), s.triangles = std::move(triangles);
  for (Animation& a : motions)
    if (a.triangleCount > 0) s.animations.push_back(std::move(a));
  poseScene(s, 0.0f);
}

}  // namespace restir
