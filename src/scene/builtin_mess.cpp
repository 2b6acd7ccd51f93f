// Colorful Mess (simple, many lights): a ground plane, a few boxes, a pyramid, a ring of
// pillars and an octagonal tower, with many small one-sided emissive triangles in saturated
// colours scattered above and among them, randomly oriented with a
// bias towards facing down (so that most of them light the ground and the shapes).
// Units: metres, y up, the scene spans about 24 m.
// Keys: seed (default 1), emitters (exact number of emissive triangles, default 6000, range
// 1..4000000), colors (palette size, default 32, range 1..256), size (emitter edge length in
// metres, default 0.15, range 0.001..2), radiance (default 8).
#include <cmath>

#include "scene/builtin.h"
#include "scene/builtin_shapes.h"

namespace restir {

Scene makeMess(Params& p) {
  uint64_t seed = uint64_t(p.getInt("seed", 1));
  size_t emitters = size_t(p.getInt("emitters", 6000, 1, 4000000));
  int colors = int(p.getInt("colors", 32, 1, 256));
  float size = float(p.getFloat("size", 0.15, 0.001, 2.0));
  float radiance = float(p.getFloat("radiance", 8.0, 0.0, 1e6));

  Scene s;
  s.triangles.reserve(emitters + 2048);
  s.positions.reserve(3 * emitters + 4096);
  shapes::Rng rng(seed, 0x3E55);

  uint32_t ground = addMaterial(s, "ground", {0.6f, 0.6f, 0.6f});
  uint32_t white = addMaterial(s, "white", {0.75f, 0.75f, 0.75f});
  uint32_t clay = addMaterial(s, "clay", {0.7f, 0.5f, 0.35f});
  uint32_t stone = addMaterial(s, "stone", {0.45f, 0.45f, 0.5f});
  uint32_t light0 = uint32_t(s.materials.size());
  float hue0 = rng.uniform();
  for (int i = 0; i < colors; ++i)
    addMaterial(s, "light_" + std::to_string(i), {0.5f, 0.5f, 0.5f},
                shapes::hue(hue0 + float(i) / float(colors)) * radiance);

  // Ground, front up.
  float g = 20.0f;
  addQuad(s, {-g, 0, g}, {g, 0, g}, {g, 0, -g}, {-g, 0, -g}, ground);
  // A few boxes of random sizes and turns, kept away from the centre.
  for (int i = 0; i < 7; ++i) {
    float a = 2 * kPi * (float(i) + rng.uniform(0.0f, 0.6f)) / 7.0f, r = rng.uniform(5.0f, 9.0f);
    Vec3 half{rng.uniform(0.4f, 1.3f), rng.uniform(0.3f, 1.6f), rng.uniform(0.4f, 1.3f)};
    shapes::addBoxRotY(s, {r * std::cos(a), half.y, r * std::sin(a)}, half, rng.uniform(0.0f, 90.0f),
                       i % 2 ? white : clay, false);
  }
  // A pyramid (square base, 4 sides) in the middle.
  shapes::addFrustum(s, {0, 0, 0}, 3.2f, 2.6f, 0.0f, 4, stone, false, UINT32_MAX, 0.25f * kPi);
  // A ring of 12 pillars around it, and a few lintels on top.
  for (int i = 0; i < 12; ++i) {
    float a = 2 * kPi * float(i) / 12.0f;
    shapes::addFrustum(s, {4.0f * std::cos(a), 0, 4.0f * std::sin(a)}, 3.0f, 0.25f, 0.25f, 8, white, true);
    if (i % 3 == 0) {
      float b = 2 * kPi * float(i + 1) / 12.0f;
      shapes::addBeam(s, {4.0f * std::cos(a), 3.12f, 4.0f * std::sin(a)},
                      {4.0f * std::cos(b), 3.12f, 4.0f * std::sin(b)}, 0.12f, white);
    }
  }
  // An octagonal tower behind.
  shapes::addFrustum(s, {-6.0f, 0, -8.0f}, 5.0f, 1.0f, 0.8f, 8, clay, true);

  // Emitters: centroid uniform in a cylinder of radius 11 m, height 0.2..5 m; normal biased
  // downwards (normalize(random direction + (0, -0.7, 0)): about 85% face down), one-sided.
  const float c120 = -0.5f, s120 = 0.8660254f;
  for (size_t k = 0; k < emitters; ++k) {
    float r = 11.0f * std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
    Vec3 c{r * std::cos(phi), rng.uniform(0.2f, 5.0f), r * std::sin(phi)};
    Vec3 n = normalize(rng.direction() + Vec3(0, -0.7f, 0));
    Frame f(n);
    float e = size * rng.uniform(0.6f, 1.4f) * 0.57735f;  // circumradius of the edge length
    float th = 2 * kPi * rng.uniform();
    Vec3 a = f.s * std::cos(th) + f.t * std::sin(th);
    Vec3 b = cross(n, a);  // (a, b, n) right-handed
    Vec3 p0 = c + a * e;
    Vec3 p1 = c + (a * c120 + b * s120) * e;
    Vec3 p2 = c + (a * c120 - b * s120) * e;
    addTriangle(s, p0, p1, p2, light0 + rng.index(uint32_t(colors)));  // cross(p1-p0, p2-p0) ∥ n
  }

  s.camera.position = {0.0f, 7.5f, 17.0f};
  s.camera.target = {0.0f, 1.5f, 0.0f};
  s.camera.up = {0, 1, 0};
  s.camera.fovYDeg = 45.0f;
  s.camera.width = 640;
  s.camera.height = 360;
  return s;
}

}  // namespace restir
