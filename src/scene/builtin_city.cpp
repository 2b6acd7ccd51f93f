// Night Cityscape (complex, many lights): blocks of buildings of varied heights on a street
// grid, lit windows (small emissive quads 1 cm in front of the facades, facing outwards) in
// warm and cool tones, dark glass for unlit windows, and street lamps (emissive quads facing
// down on poles) along the streets. Units: metres, y up.
// Keys: seed (default 1), emitters (exact number of emissive triangles, default 24000, range
// 1..4000000; blocks are added from the centre outwards until the count is reached), lit
// (mean fraction of lit windows, default 0.4, range 0.05..1), radiance (window radiance scale,
// default 1; windows have radiance 5..20, lamps 40), cars (default 0: N cars drive along the
// streets, looping over the city, with two headlights (radiance 60) and two tail lights (red,
// 15), 8 emissive triangles each on top of `emitters`; scene/animation.h).
#include <algorithm>
#include <cmath>
#include <vector>

#include "scene/builtin.h"
#include "scene/builtin_shapes.h"

namespace restir {

namespace {

using shapes::Rng;

constexpr float kBlock = 44.0f;   // block side (kerb to kerb)
constexpr float kStreet = 14.0f;  // street width
constexpr float kPitch = kBlock + kStreet;
constexpr float kKerb = 0.15f;  // sidewalk height
constexpr float kFloor = 3.5f;  // storey height
constexpr float kWinW = 1.5f, kWinH = 1.8f, kWinPitch = 3.0f;

struct CityBuilder {
  Scene& s;
  Rng rng;
  size_t remaining;  // emissive triangles still to place
  uint32_t concrete[4], glass, warm0, cool0, lampMat, lampOff, pole, sidewalk;
  int warmCount = 10, coolCount = 6;

  bool emit(uint32_t m, Vec3 c, Vec3 u, Vec3 v) {
    if (remaining == 0) return false;
    if (remaining == 1) {  // the last one: half a window, so the count is exact
      addTriangle(s, c - u - v, c + u - v, c + u + v, m);
      remaining = 0;
      return true;
    }
    shapes::addRect(s, c, u, v, m);
    remaining -= 2;
    return true;
  }

  /// Windows on the four facades of box [lo, hi] (floors from lo.y); `litFraction` and tone
  /// are per building.
  void windows(Vec3 lo, Vec3 hi, float litFraction, bool warm) {
    int floors = int((hi.y - lo.y - 0.8f) / kFloor);
    Vec3 up{0, 1, 0};
    for (int side = 0; side < 4; ++side) {
      Vec3 n = side == 0 ? Vec3(0, 0, 1) : side == 1 ? Vec3(0, 0, -1) : side == 2 ? Vec3(1, 0, 0) : Vec3(-1, 0, 0);
      Vec3 t = cross(up, n);  // cross(t, up) = n: the window's front faces outwards
      float width = side < 2 ? hi.x - lo.x : hi.z - lo.z;
      Vec3 centre = (lo + hi) * 0.5f;
      Vec3 face{side == 2 ? hi.x : side == 3 ? lo.x : centre.x, 0, side == 0 ? hi.z : side == 1 ? lo.z : centre.z};
      face += n * 0.01f;  // 1 cm in front of the facade
      int cols = std::max(1, int((width - 1.0f) / kWinPitch));
      float span = float(cols - 1) * kWinPitch;
      for (int f = 0; f < floors; ++f) {
        float y = lo.y + float(f) * kFloor + 0.9f + 0.5f * kWinH;
        // Whole floors tend to be lit together (offices), single windows otherwise.
        float floorLit = std::clamp(litFraction + rng.uniform(-0.3f, 0.3f), 0.0f, 1.0f);
        for (int c = 0; c < cols; ++c) {
          Vec3 wc = face + t * (-0.5f * span + float(c) * kWinPitch);
          wc.y = y;
          Vec3 u = t * (0.5f * kWinW), v = up * (0.5f * kWinH);
          bool lit = rng.chance(floorLit);
          uint32_t m = warm ? warm0 + rng.index(uint32_t(warmCount)) : cool0 + rng.index(uint32_t(coolCount));
          if (rng.chance(0.15f))
            m = warm ? cool0 + rng.index(uint32_t(coolCount)) : warm0 + rng.index(uint32_t(warmCount));
          if (!(lit && emit(m, wc, u, v))) shapes::addRect(s, wc, u, v, glass);
        }
      }
    }
  }

  /// One block: a sidewalk slab, 2x2 or 3x2 lots with buildings (taller near the centre,
  /// setbacks on tall ones) and street lamps along its four edges.
  void block(int bi, int bj, float centreFalloff, float litMean) {
    float x0 = float(bi) * kPitch - 0.5f * kBlock, z0 = float(bj) * kPitch - 0.5f * kBlock;
    addBox(s, Box{{x0, 0, z0}, {x0 + kBlock, kKerb, z0 + kBlock}}, sidewalk, false);
    float dist = std::sqrt(float(bi * bi + bj * bj));
    int nx = rng.chance(0.5f) ? 2 : 3, nz = 2;
    float lotX = (kBlock - 4.0f) / float(nx), lotZ = (kBlock - 4.0f) / float(nz);
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < nz; ++j) {
        if (rng.chance(0.06f)) continue;  // an empty lot (a plaza)
        float inset = rng.uniform(0.5f, 2.0f);
        Vec3 lo{x0 + 2.0f + float(i) * lotX + inset, kKerb, z0 + 2.0f + float(j) * lotZ + inset};
        Vec3 hi{x0 + 2.0f + float(i + 1) * lotX - inset, 0, z0 + 2.0f + float(j + 1) * lotZ - inset};
        float tall = std::exp(-dist * centreFalloff);
        float h = 9.0f + rng.uniform(0.3f, 1.0f) * (15.0f + 95.0f * tall * rng.uniform(0.2f, 1.0f));
        float lit = std::clamp(litMean + rng.uniform(-0.3f, 0.35f), 0.02f, 1.0f);
        bool warm = rng.chance(0.6f);
        uint32_t mat = concrete[rng.index(4)];
        if (h > 40.0f && rng.chance(0.7f)) {  // podium and a set-back tower
          float hp = std::round(h * rng.uniform(0.25f, 0.5f) / kFloor) * kFloor;
          hi.y = kKerb + hp;
          addBox(s, Box{lo, hi}, mat, false);
          windows(lo, hi, lit, warm);
          float sb = rng.uniform(2.0f, 4.0f);
          Vec3 tlo{lo.x + sb, hi.y, lo.z + sb}, thi{hi.x - sb, kKerb + h, hi.z - sb};
          addBox(s, Box{tlo, thi}, mat, false);
          windows(tlo, thi, lit, warm);
          hi = thi, lo = tlo;
        } else {
          hi.y = kKerb + h;
          addBox(s, Box{lo, hi}, mat, false);
          windows(lo, hi, lit, warm);
        }
        if (rng.chance(0.5f)) {  // roof box (machinery)
          Vec3 c = (lo + hi) * 0.5f;
          addBox(s, Box{{c.x - 2.5f, hi.y, c.z - 2.0f}, {c.x + 2.5f, hi.y + 2.5f, c.z + 2.0f}}, concrete[0], false);
        }
      }
    // Street lamps: 3 per edge, on the sidewalk 0.8 m from the kerb, arm over the street.
    for (int e = 0; e < 4; ++e)
      for (int k = 0; k < 3; ++k) {
        float a = -0.5f * kBlock + kBlock * (float(k) + 0.5f) / 3.0f;
        Vec3 out = e == 0 ? Vec3(0, 0, 1) : e == 1 ? Vec3(0, 0, -1) : e == 2 ? Vec3(1, 0, 0) : Vec3(-1, 0, 0);
        Vec3 along = cross(Vec3(0, 1, 0), out);
        Vec3 base = Vec3(x0 + 0.5f * kBlock, kKerb, z0 + 0.5f * kBlock) + out * (0.5f * kBlock - 0.8f) + along * a;
        float ph = 7.5f;
        shapes::addBeam(s, base, base + Vec3(0, ph, 0), 0.08f, pole);
        Vec3 head = base + Vec3(0, ph, 0) + out * 1.6f;
        shapes::addBeam(s, base + Vec3(0, ph, 0), head, 0.05f, pole);
        addBox(s, Box{head + Vec3(-0.35f, -0.12f, -0.35f), head + Vec3(0.35f, 0.08f, 0.35f)}, pole);
        // Emitter just under the lamp housing, front facing down: cross(u, v) = -y.
        Vec3 c = head + Vec3(0, -0.13f, 0);
        if (!emit(lampMat, c, Vec3(0.3f, 0, 0), Vec3(0, 0, 0.3f)))
          shapes::addRect(s, c, Vec3(0.3f, 0, 0), Vec3(0, 0, 0.3f), lampOff);
      }
  }
};

}  // namespace

namespace {
/// Cars on the streets' centre lines (right-hand traffic, lanes 3 m off the line), each driving
/// from -extent to +extent along its street at 10-16 m/s and looping; the car's body and lights
/// are one moving mesh.
void addCars(Scene& s, int cars, uint64_t seed, float extent, int maxRing, float radiance) {
  const uint32_t head = addMaterial(s, "headlight", {0.8f, 0.8f, 0.8f}, Vec3(1.0f, 0.95f, 0.85f) * (60.0f * radiance));
  const uint32_t tail = addMaterial(s, "taillight", {0.5f, 0.1f, 0.1f}, Vec3(1.0f, 0.05f, 0.02f) * (15.0f * radiance));
  uint32_t paint[3] = {addMaterial(s, "car_red", {0.4f, 0.05f, 0.04f}), addMaterial(s, "car_grey", {0.3f, 0.3f, 0.32f}),
                       addMaterial(s, "car_blue", {0.05f, 0.1f, 0.35f})};
  Rng rng(seed, 0xCA75);
  std::vector<int32_t> group(s.triangles.size(), -1);
  std::vector<Animation> motions;
  std::vector<Vec3> pivots;
  const Vec3 up{0, 1, 0};
  for (int c = 0; c < cars; ++c) {
    const bool alongZ = rng.index(2) == 0;
    const float dir = rng.index(2) == 0 ? 1.0f : -1.0f;
    const float line = (float(int(rng.index(uint32_t(2 * maxRing + 2))) - maxRing - 1) + 0.5f) * kPitch;
    const Vec3 forward = alongZ ? Vec3(0, 0, dir) : Vec3(dir, 0, 0), side = cross(up, forward);
    // Built at the start of its path; its lane is to the right of the centre line.
    const Vec3 start = (alongZ ? Vec3(line, 0, 0) : Vec3(0, 0, line)) - side * 3.0f - forward * extent;
    const Vec3 half = (alongZ ? Vec3(0.9f, 0.7f, 2.1f) : Vec3(2.1f, 0.7f, 0.9f));
    addBox(s,
           Box{start + Vec3(0, kKerb, 0) - Vec3(half.x, 0, half.z), start + Vec3(half.x, kKerb + 2 * half.y, half.z)},
           paint[rng.index(3)], false);
    for (float k : {-1.0f, 1.0f}) {
      const Vec3 lamp = start + Vec3(0, kKerb + 0.6f, 0) + side * (0.6f * k);
      shapes::addRect(s, lamp + forward * 2.11f, side * 0.14f, up * 0.07f, head);   // faces forward
      shapes::addRect(s, lamp - forward * 2.11f, -side * 0.14f, up * 0.06f, tail);  // faces back
    }
    group.resize(s.triangles.size(), int32_t(c));
    Animation a;
    a.loop = true;
    const float speed = rng.uniform(10.0f, 16.0f), period = 2 * extent / speed, phase = rng.uniform(0.0f, period);
    Keyframe k0, k1;
    k0.time = -phase;
    k1.time = period - phase;
    k1.translation = forward * (2 * extent);
    a.keys = {k0, k1};
    motions.push_back(a);
    pivots.push_back(start);
  }
  animateGroups(s, group, std::move(motions), pivots);
}
}  // namespace

Scene makeCity(Params& p) {
  uint64_t seed = uint64_t(p.getInt("seed", 1));
  size_t emitters = size_t(p.getInt("emitters", 24000, 1, 4000000));
  float litMean = float(p.getFloat("lit", 0.4, 0.05, 1.0));
  float radiance = float(p.getFloat("radiance", 1.0, 0.0, 1e6));

  Scene s;
  // Rough size: ~300 triangles per lit window pair over all geometry; reserve generously.
  size_t estTris = size_t(double(emitters) * (1.0 + 1.6 / litMean)) + 4096;
  s.triangles.reserve(estTris);
  s.positions.reserve(estTris * 2);

  CityBuilder b{s, Rng(seed, 0xC17F), emitters, {}, 0, 0, 0, 0, 0, 0, 0};
  b.concrete[0] = addMaterial(s, "concrete", {0.35f, 0.34f, 0.33f});
  b.concrete[1] = addMaterial(s, "concrete_warm", {0.42f, 0.36f, 0.30f});
  b.concrete[2] = addMaterial(s, "concrete_dark", {0.18f, 0.18f, 0.2f});
  b.concrete[3] = addMaterial(s, "brick", {0.38f, 0.2f, 0.15f});
  b.glass = addMaterial(s, "dark_glass", {0.03f, 0.035f, 0.045f});
  uint32_t asphalt = addMaterial(s, "asphalt", {0.06f, 0.06f, 0.065f});
  b.sidewalk = addMaterial(s, "sidewalk", {0.3f, 0.3f, 0.28f});
  b.pole = addMaterial(s, "lamp_pole", {0.12f, 0.12f, 0.12f});
  b.lampOff = addMaterial(s, "lamp_off", {0.7f, 0.7f, 0.6f});
  // Palette: warm (tungsten, 2400-3200 K) and cool (fluorescent, LED, screens) windows.
  Rng pal(seed, 0xC0102);
  b.warm0 = uint32_t(s.materials.size());
  for (int i = 0; i < b.warmCount; ++i) {
    float t = pal.uniform();
    Vec3 c = Vec3(1.0f, 0.55f + 0.25f * t, 0.22f + 0.3f * t);
    addMaterial(s, "window_warm_" + std::to_string(i), {0.6f, 0.6f, 0.6f}, c * (pal.uniform(5.0f, 20.0f) * radiance));
  }
  b.cool0 = uint32_t(s.materials.size());
  for (int i = 0; i < b.coolCount; ++i) {
    float t = pal.uniform();
    Vec3 c = Vec3(0.6f + 0.25f * t, 0.8f + 0.1f * t, 1.0f);
    addMaterial(s, "window_cool_" + std::to_string(i), {0.6f, 0.6f, 0.6f}, c * (pal.uniform(5.0f, 15.0f) * radiance));
  }
  b.lampMat = addMaterial(s, "street_lamp", {0.7f, 0.7f, 0.6f}, Vec3(1.0f, 0.62f, 0.28f) * (40.0f * radiance));

  // Blocks in rings around (0, 0) until the emitter count is reached. The height falloff is
  // set from the expected city radius so that the skyline peaks in the middle at any count.
  float expectedRings = std::max(1.0f, std::sqrt(float(emitters) / 500.0f) * 0.5f);
  float falloff = 1.2f / expectedRings;
  int maxRing = 0;
  for (int ring = 0; b.remaining > 0; ++ring) {
    maxRing = ring;
    for (int i = -ring; i <= ring && b.remaining > 0; ++i)
      for (int j = -ring; j <= ring && b.remaining > 0; ++j)
        if (std::max(std::abs(i), std::abs(j)) == ring) b.block(i, j, falloff, litMean);
  }

  // Ground (asphalt streets) under the whole grid plus a margin; front faces up.
  float ext = (float(maxRing) + 0.5f) * kPitch + 30.0f;
  addQuad(s, {-ext, 0, ext}, {ext, 0, ext}, {ext, 0, -ext}, {-ext, 0, -ext}, asphalt);

  // Elevated view down the avenue at x = pitch/2 from beyond the south edge, looking north.
  float edge = (float(maxRing) + 0.5f) * kPitch;
  if (const int cars = int(p.getInt("cars", 0, 0, 100000)); cars > 0)
    addCars(s, cars, seed, edge + 20.0f, maxRing, radiance);
  s.camera.position = {0.5f * kPitch, 32.0f, edge + 10.0f};
  s.camera.target = {0.5f * kPitch, 12.0f, -0.3f * edge};
  s.camera.up = {0, 1, 0};
  s.camera.fovYDeg = 50.0f;
  s.camera.width = 640;
  s.camera.height = 360;
  return s;
}

}  // namespace restir
