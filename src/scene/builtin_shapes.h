// Small shape and random-number helpers shared by the procedural built-in scenes
// (builtin_city.cpp, builtin_mess.cpp, builtin_monkey.cpp, builtin_atrium.cpp,
// builtin_fairground.cpp). Header-only, internal to scene/.
#pragma once
#include <cmath>
#include <cstdint>

#include "core/rng.h"
#include "scene/mesh_builder.h"
#include "scene/scene.h"

namespace restir::shapes {

/// Deterministic stream of uniform numbers for scene generation: a pure function of
/// (seed, stream) and the draw count. Different streams give independent sequences.
class Rng {
 public:
  explicit Rng(uint64_t seed, uint64_t stream = 0) : s_(seed, 0, stream, 0) {}
  float uniform() { return s_.next(); }
  float uniform(float a, float b) { return a + (b - a) * s_.next(); }
  /// Integer in [0, n), n > 0.
  uint32_t index(uint32_t n) { return s_.nextIndex(n); }
  bool chance(float p) { return s_.next() < p; }
  /// Uniform direction on the unit sphere.
  Vec3 direction() {
    float z = 1.0f - 2.0f * s_.next();
    float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
    float phi = 2.0f * kPi * s_.next();
    return {r * std::cos(phi), r * std::sin(phi), z};
  }

 private:
  Sampler s_;
};

/// Fully saturated colour of hue h in [0, 1) (HSV with s = v = 1).
inline Vec3 hue(float h) {
  h = (h - std::floor(h)) * 6.0f;
  float x = 1.0f - std::fabs(std::fmod(h, 2.0f) - 1.0f);
  switch (int(h) % 6) {
    case 0:
      return {1, x, 0};
    case 1:
      return {x, 1, 0};
    case 2:
      return {0, 1, x};
    case 3:
      return {0, x, 1};
    case 4:
      return {x, 0, 1};
    default:
      return {1, 0, x};
  }
}

/// Rectangle centred at c with half-edge vectors u and v; its front side faces cross(u, v).
inline void addRect(Scene& s, Vec3 c, Vec3 u, Vec3 v, uint32_t m) {
  addQuad(s, c - u - v, c + u - v, c + u + v, c - u + v, m);
}

/// Quad whose front is turned towards `towards` (the winding is flipped when needed).
inline void addQuadFacing(Scene& s, Vec3 p0, Vec3 p1, Vec3 p2, Vec3 p3, Vec3 towards, uint32_t m) {
  if (dot(cross(p1 - p0, p2 - p0), towards) < 0)
    addQuad(s, p3, p2, p1, p0, m);
  else
    addQuad(s, p0, p1, p2, p3, m);
}

/// Beam (square cross-section of half-width w) from a to b, four sides and two caps.
inline void addBeam(Scene& s, Vec3 a, Vec3 b, float w, uint32_t m, bool caps = true) {
  Vec3 d = b - a;
  float len = length(d);
  if (!(len > 0)) return;
  Frame f(d / len);
  Vec3 e[4] = {(f.s + f.t) * w, (f.t - f.s) * w, (-f.s - f.t) * w, (f.s - f.t) * w};
  for (int i = 0; i < 4; ++i) {
    Vec3 p = e[i], q = e[(i + 1) % 4];
    addQuadFacing(s, a + p, a + q, b + q, b + p, p + q, m);
  }
  if (caps) {
    addQuadFacing(s, a + e[0], a + e[1], a + e[2], a + e[3], -d, m);
    addQuadFacing(s, b + e[0], b + e[1], b + e[2], b + e[3], d, m);
  }
}

/// Axis-aligned box rotated by `deg` degrees about the vertical axis through its centre.
inline void addBoxRotY(Scene& s, Vec3 centre, Vec3 half, float deg, uint32_t m, bool bottom = true) {
  Scene b;
  addBox(b, Box{-half, half}, m, bottom);
  appendTransformed(s, b, Affine::translate(centre) * Affine::rotate({0, 1, 0}, deg));
}

/// Prism of `n` sides around the vertical axis: radius r0 at y0, r1 at y1 (r1 = 0: a cone or
/// pyramid). Sides face outwards; a top cap is added when r1 > 0 and `top` is set.
inline void addFrustum(Scene& s, Vec3 base, float y1, float r0, float r1, int n, uint32_t m, bool top = true,
                       uint32_t stripe = UINT32_MAX, float phase = 0.0f) {
  for (int i = 0; i < n; ++i) {
    float a0 = phase + 2 * kPi * float(i) / float(n), a1 = phase + 2 * kPi * float(i + 1) / float(n);
    Vec3 d0{std::cos(a0), 0, std::sin(a0)}, d1{std::cos(a1), 0, std::sin(a1)};
    Vec3 p0 = base + d0 * r0, p1 = base + d1 * r0;
    Vec3 q0 = Vec3(base.x, y1, base.z) + d0 * r1, q1 = Vec3(base.x, y1, base.z) + d1 * r1;
    uint32_t mm = (stripe != UINT32_MAX && (i & 1)) ? stripe : m;
    Vec3 out = (d0 + d1) * 0.5f;
    if (r1 > 0)
      addQuadFacing(s, p0, p1, q1, q0, out, mm);
    else if (dot(cross(p1 - p0, q0 - p0), out) >= 0)
      addTriangle(s, p0, p1, q0, mm);
    else
      addTriangle(s, p0, q0, p1, mm);
    if (top && r1 > 0) {
      Vec3 c{base.x, y1, base.z};
      if (cross(q0 - c, q1 - c).y >= 0)
        addTriangle(s, c, q0, q1, m);
      else
        addTriangle(s, c, q1, q0, m);
    }
  }
}

}  // namespace restir::shapes
