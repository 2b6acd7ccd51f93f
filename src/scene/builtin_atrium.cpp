// Atrium (complex, few lights; a procedural stand-in for Crytek Sponza): a 30 m x 10 m
// courtyard along x with two floors of arcades on both long sides (columns, round arches
// made of segments, a gallery floor, a balustrade with balusters on the first floor, an
// attic wall above), closed end walls, vases in the courtyard and coloured drapes hanging in
// the first-floor arches. Lit by at most 8 one-sided area lights (quads, 2 triangles each):
// light 0 is a skylight panel above the courtyard facing down, lights 1..7 are lamps under the
// arcade and gallery ceilings facing down, so most points see the lights only in part.
// Units: metres, y up; the camera stands at the west end of the courtyard looking east.
// Keys: seed (default 1; jitters lamp positions and picks drape colours), emitters (number of
// area lights, default 6, range 1..8; emissive triangles = 2 x emitters), radiance (scale,
// default 1).
#include <cmath>

#include "scene/builtin.h"
#include "scene/builtin_shapes.h"

namespace restir {

namespace {

constexpr float kHalfLen = 15.0f;  // courtyard spans x in [-15, 15]
constexpr float kColLine = 5.0f;   // arcade column lines at z = +-5
constexpr float kOuter = 9.0f;     // outer walls at z = +-9
constexpr float kBay = 3.0f;       // column spacing
constexpr float kWall = 0.3f;      // half thickness of the arcade wall
constexpr float kFloor1 = 5.0f;    // gallery floor (top of slab)
constexpr float kRoof = 9.5f;      // gallery roof (top of slab)
constexpr float kTop = 12.0f;      // top of the attic and outer walls

/// One arcade side (sign = +1 for z > 0): columns from y0 to the spring line, round arches,
/// and the wall above them up to yTop.
void arcade(Scene& s, float sign, float y0, float spring, float yTop, float colR, uint32_t stone) {
  const int K = 10;  // arch segments
  float zf = sign * (kColLine - kWall), zb = sign * (kColLine + kWall);
  Vec3 toCourt{0, 0, -sign};
  int bays = int(2 * kHalfLen / kBay);
  for (int b = 0; b <= bays; ++b) {
    float x = -kHalfLen + float(b) * kBay;
    shapes::addFrustum(s, {x, y0, sign * kColLine}, spring, colR, colR, 8, stone, false);
    addBox(s,
           Box{{x - colR - 0.1f, y0, sign * kColLine - colR - 0.1f},
               {x + colR + 0.1f, y0 + 0.3f, sign * kColLine + colR + 0.1f}},
           stone, false);
    addBox(s, Box{{x - colR - 0.12f, spring - 0.25f, zf}, {x + colR + 0.12f, spring, zb}}, stone, false);  // capital
    if (b == bays) break;
    float xc = x + 0.5f * kBay, R = 0.5f * kBay;
    for (int k = 0; k < K; ++k) {
      float a0 = kPi * float(k) / float(K), a1 = kPi * float(k + 1) / float(K);
      Vec3 p0{xc - R * std::cos(a0), spring + R * std::sin(a0), 0},
          p1{xc - R * std::cos(a1), spring + R * std::sin(a1), 0};
      Vec3 t0{p0.x, yTop, 0}, t1{p1.x, yTop, 0};
      auto at = [](Vec3 v, float z) { return Vec3(v.x, v.y, z); };
      shapes::addQuadFacing(s, at(p0, zf), at(p1, zf), at(t1, zf), at(t0, zf), toCourt, stone);  // spandrel, court side
      shapes::addQuadFacing(s, at(p0, zb), at(p1, zb), at(t1, zb), at(t0, zb), -toCourt,
                            stone);  // spandrel, gallery side
      Vec3 mid = (p0 + p1) * 0.5f;
      shapes::addQuadFacing(s, at(p0, zf), at(p1, zf), at(p1, zb), at(p0, zb), Vec3(xc, spring, 0) - mid,
                            stone);  // intrados
    }
  }
}

}  // namespace

Scene makeAtrium(Params& p) {
  uint64_t seed = uint64_t(p.getInt("seed", 1));
  int lights = int(p.getInt("emitters", 6, 1, 8));
  float radiance = float(p.getFloat("radiance", 1.0, 0.0, 1e6));
  shapes::Rng rng(seed, 0xA781);

  Scene s;
  s.triangles.reserve(16384);
  s.positions.reserve(32768);
  uint32_t stone = addMaterial(s, "stone", {0.62f, 0.57f, 0.5f});
  uint32_t floorMat = addMaterial(s, "floor", {0.5f, 0.45f, 0.4f});
  uint32_t plaster = addMaterial(s, "plaster", {0.7f, 0.66f, 0.58f});
  uint32_t wood = addMaterial(s, "wood", {0.35f, 0.22f, 0.12f});
  uint32_t terracotta = addMaterial(s, "terracotta", {0.55f, 0.25f, 0.15f});
  const Vec3 drapeColours[4] = {{0.6f, 0.06f, 0.05f}, {0.07f, 0.4f, 0.1f}, {0.08f, 0.12f, 0.5f}, {0.6f, 0.45f, 0.08f}};
  uint32_t drape0 = uint32_t(s.materials.size());
  for (int i = 0; i < 4; ++i) addMaterial(s, "drape_" + std::to_string(i), drapeColours[i]);

  // Floor over the whole building (front up), outer walls, end walls (both facing inwards).
  float L = kHalfLen, O = kOuter;
  addQuad(s, {-L, 0, O}, {L, 0, O}, {L, 0, -O}, {-L, 0, -O}, floorMat);
  addQuad(s, {-L, 0, -O}, {L, 0, -O}, {L, kTop, -O}, {-L, kTop, -O}, plaster);  // north, +z
  addQuad(s, {L, 0, O}, {-L, 0, O}, {-L, kTop, O}, {L, kTop, O}, plaster);      // south, -z
  addQuad(s, {-L, 0, O}, {-L, 0, -O}, {-L, kTop, -O}, {-L, kTop, O}, plaster);  // west, +x
  addQuad(s, {L, 0, -O}, {L, 0, O}, {L, kTop, O}, {L, kTop, -O}, plaster);      // east, -x

  for (float sign : {1.0f, -1.0f}) {
    float zIn = sign * (kColLine - kWall), zOut = sign * O;
    Box gallery{{-L, kFloor1 - 0.3f, std::min(zIn, zOut)}, {L, kFloor1, std::max(zIn, zOut)}};
    addBox(s, gallery, stone);
    Box roof{{-L, kRoof - 0.3f, std::min(zIn, zOut)}, {L, kRoof, std::max(zIn, zOut)}};
    addBox(s, roof, wood);
    arcade(s, sign, 0.0f, 3.2f, kFloor1 - 0.3f, 0.3f, stone);
    arcade(s, sign, kFloor1, 7.7f, kRoof - 0.3f, 0.2f, stone);
    // Attic wall above the gallery roof along the column line, and a cornice.
    addBox(s, Box{{-L, kRoof, sign * kColLine - kWall}, {L, kTop, sign * kColLine + kWall}}, plaster, false);
    addBox(
        s,
        Box{{-L, kRoof - 0.15f, std::min(zIn, zIn - sign * 0.3f)}, {L, kRoof + 0.1f, std::max(zIn, zIn - sign * 0.3f)}},
        stone, false);
    // Balustrade on the gallery: rail, plinth and balusters between the first-floor columns.
    float zb = sign * kColLine;
    addBox(s, Box{{-L, kFloor1, zb - 0.12f}, {L, kFloor1 + 0.12f, zb + 0.12f}}, stone, false);
    addBox(s, Box{{-L, kFloor1 + 0.9f, zb - 0.1f}, {L, kFloor1 + 1.0f, zb + 0.1f}}, stone, false);
    for (float x = -L + 0.45f; x < L - 0.3f; x += 0.3f) {
      if (std::fabs(std::remainder(x + L, kBay)) < 0.35f) continue;  // columns there
      shapes::addFrustum(s, {x, kFloor1 + 0.12f, zb}, kFloor1 + 0.9f, 0.05f, 0.035f, 6, stone, false);
    }
    // Drapes in some first-floor bays, inside the gallery just behind the arches: wavy
    // strips hanging from under the roof down to the rail.
    for (int b = 0; b < int(2 * L / kBay); ++b) {
      if (!rng.chance(0.6f)) continue;
      uint32_t m = drape0 + rng.index(4);
      float x0 = -L + float(b) * kBay + 0.45f, x1 = x0 + kBay - 0.9f;
      float z = sign * (kColLine + kWall + 0.25f), yHi = kRoof - 0.35f, yLo = kFloor1 + rng.uniform(0.3f, 1.2f);
      const int strips = 10;
      for (int k = 0; k < strips; ++k) {
        float xa = x0 + (x1 - x0) * float(k) / strips, xb = x0 + (x1 - x0) * float(k + 1) / strips;
        float za = z + sign * 0.1f * float((k & 1) ? 1 : -1), zb2 = z + sign * 0.1f * float((k & 1) ? -1 : 1);
        shapes::addQuadFacing(s, {xa, yLo, za}, {xb, yLo, zb2}, {xb, yHi, zb2}, {xa, yHi, za}, {0, 0, -sign}, m);
      }
    }
  }
  // End walls of the galleries are the building's end walls; a few vases in the courtyard.
  for (int i = 0; i < 6; ++i) {
    float x = -10.0f + 4.0f * float(i);
    float z = (i % 2 ? 1.0f : -1.0f) * 3.2f;
    shapes::addFrustum(s, {x, 0, z}, 0.4f, 0.45f, 0.45f, 12, stone, true);
    shapes::addFrustum(s, {x, 0.4f, z}, 1.1f, 0.3f, 0.5f, 12, terracotta, false);
  }

  // Lights. 0: skylight above the courtyard, facing down (cross(u, v) = -y).
  struct Lamp {
    Vec3 c;
    float half;
    Vec3 radiance;
  };
  Vec3 warm = Vec3(1.0f, 0.75f, 0.45f) * 30.0f;
  Lamp lamps[8] = {
      {{0.0f, kTop + 1.0f, 0.0f}, 0.0f, Vec3(0.9f, 0.95f, 1.0f) * 3.0f},
      {{-9.0f, kFloor1 - 0.6f, 7.0f}, 0.3f, warm},
      {{7.5f, kFloor1 - 0.6f, -7.0f}, 0.3f, warm},
      {{-1.5f, kFloor1 - 0.6f, -7.0f}, 0.3f, warm},
      {{4.5f, kFloor1 - 0.6f, 7.0f}, 0.3f, warm},
      {{-6.0f, kRoof - 0.6f, 7.0f}, 0.25f, warm},
      {{10.5f, kRoof - 0.6f, -7.0f}, 0.25f, warm},
      {{12.0f, kFloor1 - 0.6f, 7.0f}, 0.3f, warm},
  };
  for (int i = 0; i < lights; ++i) {
    Lamp l = lamps[i];
    Vec3 u{0.3f, 0, 0}, v{0, 0, 0.3f};
    if (i == 0) {
      u = {7.0f, 0, 0};
      v = {0, 0, 3.0f};
    } else {
      u = {l.half, 0, 0};
      v = {0, 0, l.half};
      l.c.x += rng.uniform(-1.0f, 1.0f);
      // A small lamp housing above the emitter.
      addBox(
          s,
          Box{l.c + Vec3(-l.half - 0.05f, 0.005f, -l.half - 0.05f), l.c + Vec3(l.half + 0.05f, 0.3f, l.half + 0.05f)},
          wood, false);
    }
    uint32_t m = addMaterial(s, "light_" + std::to_string(i), {0.8f, 0.8f, 0.8f}, l.radiance * radiance);
    shapes::addRect(s, l.c, u, v, m);
  }

  s.camera.position = {-13.5f, 1.7f, 0.6f};
  s.camera.target = {8.0f, 4.6f, -0.4f};
  s.camera.up = {0, 1, 0};
  s.camera.fovYDeg = 60.0f;
  s.camera.width = 640;
  s.camera.height = 360;
  return s;
}

}  // namespace restir
