// Fairground (scaling; in the spirit of Bitterli et al.'s Amusement Park): a grid of 44 m
// cells, each holding a ride (Ferris wheel, carousel, or a cluster of striped tents), with
// poles along the cell boundaries and strings of small bulbs on sagging cables between them,
// on the rides' rims, spokes, ridges and legs, and from the carousel tops to the poles.
// Bulbs are spread evenly by arc length over all light paths, so the scene has EXACTLY the
// requested number of emissive triangles. The grid grows with the count (2x2 cells up to
// 160,000 emitters, then ceil(sqrt(emitters / 40,000)) per side, at most 10x10), so the bulb
// spacing stays a few centimetres at large counts; the camera frames the whole park.
// Units: metres, y up.
// Keys: seed (default 1; picks the rides, colours and tent placement), emitters (emissive
// triangles, default 10000, range 1000..4000000), bulb ("tetrahedron": a tiny tetrahedron of
// 4 one-sided outward triangles, the default, with the last bulb partial when emitters is not a
// multiple of 4; or "triangle": one triangle facing down), lit (how many of the bulbs'
// triangles emit, default all: the others are dark, the geometry the same), radiance (scale,
// default 1; bulbs have radiance 30), animate (default false: with true, the Ferris wheels
// turn, the carousels spin and the cables with their bulbs swing between their poles; the same
// geometry and bulbs, reordered so that each moving part is one mesh).
#include <algorithm>
#include <cmath>
#include <vector>

#include "scene/builtin.h"
#include "scene/builtin_shapes.h"

namespace restir {

namespace {

constexpr float kCell = 44.0f;
constexpr float kPoleH = 7.0f;

enum Pattern : uint8_t { kSolid, kCycle };

struct LightSeg {
  Vec3 a, b;
  uint32_t colour;  // palette index (the first of 4 when cycling)
  Pattern pattern;
  int32_t group;  // the moving part it belongs to (-1: static)
};

/// A turn about `axis` through the pivot: keys every 60 degrees over one period, looping.
Animation turning(Vec3 axis, float period) {
  Animation a;
  a.loop = true;
  for (int k = 0; k <= 6; ++k) {
    Keyframe key;
    key.time = period * float(k) / 6.0f;
    key.rotation = Quat::axisAngle(axis, 60.0f * float(k));
    a.keys.push_back(key);
  }
  return a;
}
/// A swing of +-deg about `axis` through the pivot, looping with `period`.
Animation swinging(Vec3 axis, float deg, float period) {
  Animation a;
  a.loop = true;
  const float angle[5] = {0, deg, 0, -deg, 0};
  for (int k = 0; k < 5; ++k) {
    Keyframe key;
    key.time = period * float(k) / 4.0f;
    key.rotation = Quat::axisAngle(axis, angle[k]);
    a.keys.push_back(key);
  }
  return a;
}

struct Park {
  Scene& s;
  shapes::Rng& rng;
  bool animate;
  std::vector<LightSeg> segs;
  // Moving parts: the group new triangles and segments join (-1: static), each triangle's
  // group, and each group's motion and pivot.
  int32_t group = -1;
  std::vector<int32_t> triangleGroup;
  std::vector<Animation> motions;
  std::vector<Vec3> pivots;

  /// Triangles made so far belong to the current group; later ones to `g`.
  void setGroup(int32_t g) {
    triangleGroup.resize(s.triangles.size(), group);
    group = g;
  }
  int32_t newGroup(Animation motion, Vec3 pivot) {
    motions.push_back(std::move(motion));
    pivots.push_back(pivot);
    return int32_t(motions.size()) - 1;
  }
  void path(const std::vector<Vec3>& pts, uint32_t colour, Pattern pat) {
    for (size_t i = 0; i + 1 < pts.size(); ++i) segs.push_back({pts[i], pts[i + 1], colour, pat, group});
  }
  /// Sagging cable from a to b (parabola approximating a catenary), 12 segments.
  void cable(Vec3 a, Vec3 b, float sag, uint32_t colour, Pattern pat) {
    std::vector<Vec3> pts;
    for (int i = 0; i <= 12; ++i) {
      float t = float(i) / 12.0f;
      pts.push_back(a + (b - a) * t - Vec3(0, 4.0f * sag * t * (1 - t), 0));
    }
    path(pts, colour, pat);
  }
  std::vector<Vec3> circle(Vec3 c, float r, int n, bool vertical) {
    std::vector<Vec3> pts;
    for (int i = 0; i <= n; ++i) {
      float a = 2 * kPi * float(i) / float(n);
      pts.push_back(vertical ? c + Vec3(r * std::cos(a), r * std::sin(a), 0)
                             : c + Vec3(r * std::cos(a), 0, r * std::sin(a)));
    }
    return pts;
  }

  void ferrisWheel(Vec3 c, uint32_t steel, uint32_t cabin, uint32_t colour) {
    const float R = 12.0f, H = R + 2.5f;
    const int rim = 48, spokes = 16;
    Vec3 hub{c.x, H, c.z};
    const int32_t wheel = animate ? newGroup(turning({0, 0, 1}, 60.0f), hub) : -1;  // one turn a minute
    for (float dz : {-1.5f, 1.5f}) {
      Vec3 h = hub + Vec3(0, 0, dz);
      setGroup(wheel);
      std::vector<Vec3> ring = circle(h, R, rim, true);
      for (int i = 0; i < rim; ++i) shapes::addBeam(s, ring[i], ring[i + 1], 0.12f, steel, false);
      path(ring, colour, kCycle);
      for (int k = 0; k < spokes; ++k) {
        Vec3 e = ring[size_t(k * rim / spokes)];
        shapes::addBeam(s, h, e, 0.06f, steel, false);
        path({h, e}, colour + uint32_t(k % 2), kSolid);
      }
      setGroup(-1);
      for (float dx : {-6.5f, 6.5f}) {  // A-frame legs
        Vec3 foot{c.x + dx, 0, c.z + dz * 1.8f};
        shapes::addBeam(s, foot, h, 0.2f, steel);
        path({foot, h}, 0, kSolid);
      }
    }
    shapes::addBeam(s, hub + Vec3(0, 0, -2.0f), hub + Vec3(0, 0, 2.0f), 0.35f, steel);
    setGroup(wheel);
    for (int k = 0; k < spokes; ++k) {  // gondolas hang below the rim points
      float a = 2 * kPi * float(k) / float(spokes);
      Vec3 p = hub + Vec3(R * std::cos(a), R * std::sin(a) - 1.3f, 0);
      addBox(s, Box{p - Vec3(0.8f, 0.7f, 1.1f), p + Vec3(0.8f, 0.7f, 1.1f)}, cabin);
    }
    setGroup(-1);
  }

  void carousel(Vec3 c, uint32_t wood, uint32_t roofA, uint32_t roofB, uint32_t gold, uint32_t colour,
                const std::vector<Vec3>& poleTops) {
    setGroup(animate ? newGroup(turning({0, 1, 0}, 20.0f), c) : -1);  // a turn every 20 s
    shapes::addFrustum(s, c, 0.6f, 7.0f, 7.0f, 24, wood, true);
    shapes::addFrustum(s, c + Vec3(0, 0.6f, 0), 5.2f, 1.2f, 1.2f, 12, gold, false);
    for (int i = 0; i < 16; ++i) {
      float a = 2 * kPi * (float(i) + 0.5f) / 16.0f;
      Vec3 b = c + Vec3(5.8f * std::cos(a), 0.6f, 5.8f * std::sin(a));
      shapes::addBeam(s, b, b + Vec3(0, 4.4f, 0), 0.05f, gold);
      float y = 1.4f + 0.5f * float(i % 3);
      shapes::addBoxRotY(s, b + Vec3(0, y, 0), {0.2f, 0.35f, 0.7f}, -a * 180.0f / kPi, roofA);  // a "horse"
    }
    shapes::addFrustum(s, c + Vec3(0, 4.4f, 0), 5.0f, 7.6f, 7.6f, 24, roofB, false, roofA);  // valance
    shapes::addFrustum(s, c + Vec3(0, 5.0f, 0), 8.5f, 7.6f, 0.0f, 24, roofA, false, roofB);  // cone roof
    Vec3 apex = c + Vec3(0, 8.5f, 0);
    path(circle(c + Vec3(0, 5.0f, 0), 7.65f, 48, false), colour, kCycle);
    path(circle(c + Vec3(0, 4.45f, 0), 7.65f, 48, false), colour + 2, kCycle);
    path(circle(c + Vec3(0, 0.62f, 0), 7.05f, 48, false), 0, kSolid);
    for (int i = 0; i < 24; i += 2) {
      float a = 2 * kPi * float(i) / 24.0f;
      path({c + Vec3(7.65f * std::cos(a), 5.0f, 7.65f * std::sin(a)), apex + Vec3(0, 0.05f, 0)}, colour + 1, kSolid);
    }
    setGroup(-1);  // the cables to the poles stay
    for (Vec3 t : poleTops) cable(apex, t, 1.5f, colour, kCycle);
  }

  void tents(Vec3 c, uint32_t canvasA, uint32_t canvasB, uint32_t wood, uint32_t colour) {
    int n = 2 + int(rng.index(3));
    for (int i = 0; i < n; ++i) {
      float a = 2 * kPi * (float(i) / float(n) + rng.uniform(0.0f, 0.15f));
      float r = rng.uniform(4.0f, 9.0f), tr = rng.uniform(2.5f, 4.0f);
      Vec3 b = c + Vec3(r * std::cos(a), 0, r * std::sin(a));
      const int sides = 10;
      shapes::addFrustum(s, b, 2.4f, tr, tr, sides, canvasA, false, canvasB);
      shapes::addFrustum(s, b + Vec3(0, 2.4f, 0), 2.4f + 0.9f * tr + 1.0f, tr + 0.3f, 0.0f, sides, canvasB, false,
                         canvasA);
      Vec3 top = b + Vec3(0, 2.4f + 0.9f * tr + 1.0f, 0);
      shapes::addBeam(s, top, top + Vec3(0, 1.2f, 0), 0.04f, wood);
      path(circle(b + Vec3(0, 2.42f, 0), tr + 0.32f, 40, false), colour, kCycle);
      for (int k = 0; k < sides; k += 2) {
        float ak = 2 * kPi * float(k) / float(sides);
        path({b + Vec3((tr + 0.32f) * std::cos(ak), 2.42f, (tr + 0.32f) * std::sin(ak)), top + Vec3(0, 0.03f, 0)},
             colour + 3, kSolid);
      }
    }
    shapes::addBoxRotY(s, c + Vec3(0, 1.2f, 0), {2.0f, 1.2f, 1.4f}, rng.uniform(0.0f, 90.0f), wood);  // a stall
  }
};

}  // namespace

Scene makeFairground(Params& p) {
  uint64_t seed = uint64_t(p.getInt("seed", 1));
  size_t emitters = size_t(p.getInt("emitters", 10000, 1000, 4000000));
  // The bulbs' triangles that emit (the others dark), spread evenly: the same geometry with
  // fewer emitters.
  const size_t lit = size_t(p.getInt("lit", int64_t(emitters), 1, int64_t(emitters)));
  bool tetra = p.getString("bulb", "tetrahedron", {"tetrahedron", "triangle"}) == "tetrahedron";
  float radiance = float(p.getFloat("radiance", 1.0, 0.0, 1e6));
  const bool animate = p.getBool("animate", false);
  shapes::Rng rng(seed, 0xFA12);

  Scene s;
  int g = std::clamp(int(std::ceil(std::sqrt(double(emitters) / 40000.0))), 2, 10);
  size_t bulbs = tetra ? (emitters + 3) / 4 : emitters;
  s.triangles.reserve(emitters + size_t(g * g) * 6000 + 1024);
  s.positions.reserve((tetra ? bulbs * 4 : emitters * 3) + size_t(g * g) * 12000 + 2048);

  uint32_t grass = addMaterial(s, "ground", {0.12f, 0.14f, 0.1f});
  uint32_t path = addMaterial(s, "path", {0.35f, 0.32f, 0.28f});
  uint32_t steel = addMaterial(s, "steel", {0.5f, 0.5f, 0.52f});
  uint32_t wood = addMaterial(s, "wood", {0.4f, 0.26f, 0.14f});
  uint32_t gold = addMaterial(s, "gold", {0.7f, 0.55f, 0.2f});
  uint32_t red = addMaterial(s, "canvas_red", {0.6f, 0.08f, 0.06f});
  uint32_t white = addMaterial(s, "canvas_white", {0.75f, 0.75f, 0.72f});
  uint32_t blue = addMaterial(s, "canvas_blue", {0.1f, 0.2f, 0.55f});
  uint32_t yellow = addMaterial(s, "canvas_yellow", {0.7f, 0.6f, 0.1f});
  // Bulb palette: 0-3 warm whites, then saturated colours; a cycle takes 4 consecutive entries.
  const Vec3 bulbColours[16] = {{1.0f, 0.8f, 0.55f}, {1.0f, 0.75f, 0.45f}, {1.0f, 0.85f, 0.65f}, {1.0f, 0.7f, 0.4f},
                                {1.0f, 0.1f, 0.08f}, {1.0f, 0.55f, 0.05f}, {1.0f, 0.9f, 0.1f},   {0.1f, 1.0f, 0.2f},
                                {0.1f, 0.9f, 1.0f},  {0.15f, 0.3f, 1.0f},  {0.6f, 0.15f, 1.0f},  {1.0f, 0.15f, 0.8f},
                                {1.0f, 0.4f, 0.5f},  {0.5f, 1.0f, 0.1f},   {1.0f, 0.95f, 0.9f},  {1.0f, 0.3f, 0.1f}};
  uint32_t bulb0 = uint32_t(s.materials.size());
  for (int i = 0; i < 16; ++i)
    addMaterial(s, "bulb_" + std::to_string(i), {0.8f, 0.8f, 0.8f}, bulbColours[i] * (30.0f * radiance));
  const uint32_t bulbOff = lit < emitters ? addMaterial(s, "bulb_off", {0.8f, 0.8f, 0.8f}) : 0;

  Park park{s, rng, animate, {}, -1, {}, {}, {}};
  park.segs.reserve(size_t(g * g) * 1200 + 1024);
  float E = 0.5f * kCell * float(g);
  // Ground and paths along the cell boundaries (front up).
  float M = E + 20.0f;
  addQuad(s, {-M, 0, M}, {M, 0, M}, {M, 0, -M}, {-M, 0, -M}, grass);
  for (int i = 0; i <= g; ++i) {
    float c = -E + float(i) * kCell;
    addQuad(s, {c - 3, 0.01f, E + 3}, {c + 3, 0.01f, E + 3}, {c + 3, 0.01f, -E - 3}, {c - 3, 0.01f, -E - 3}, path);
    addQuad(s, {-E - 3, 0.011f, c + 3}, {E + 3, 0.011f, c + 3}, {E + 3, 0.011f, c - 3}, {-E - 3, 0.011f, c - 3}, path);
  }
  // Poles every half cell along the boundaries, cables between neighbours.
  auto poleTop = [&](int i, int j) { return Vec3(-E + 0.5f * kCell * float(i), kPoleH, -E + 0.5f * kCell * float(j)); };
  int n = 2 * g;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      if (i % 2 && j % 2) continue;  // cell centres: the rides are there
      Vec3 t = poleTop(i, j);
      shapes::addBeam(s, {t.x, 0, t.z}, t, 0.1f, wood);
      uint32_t col = 4 * rng.index(4);
      // Animated: each cable swings +-12 degrees about the line between its poles.
      auto swing = [&](Vec3 b) {
        const float period = 3.0f + 0.4f * float(park.motions.size() % 5);
        park.group = animate ? park.newGroup(swinging(b - t, 12.0f, period), t) : -1;
      };
      if (i < n && j % 2 == 0) {
        swing(poleTop(i + 1, j));
        park.cable(t, poleTop(i + 1, j), rng.uniform(0.6f, 1.4f), col, col == 0 ? kSolid : kCycle);
      }
      if (j < n && i % 2 == 0) {
        swing(poleTop(i, j + 1));
        park.cable(t, poleTop(i, j + 1), rng.uniform(0.6f, 1.4f), col, col == 0 ? kSolid : kCycle);
      }
      park.group = -1;
    }
  // Rides: a Ferris wheel in the back middle cell, the rest drawn at random.
  for (int ci = 0; ci < g; ++ci)
    for (int cj = 0; cj < g; ++cj) {
      Vec3 c{-E + kCell * (float(ci) + 0.5f), 0, -E + kCell * (float(cj) + 0.5f)};
      uint32_t kind = (ci == g / 2 && cj == 0) ? 0 : 1 + rng.index(6);
      uint32_t col = 4 + 4 * rng.index(3);
      if (kind == 0 || kind == 1)
        park.ferrisWheel(c, steel, kind == 0 ? red : blue, col);
      else if (kind <= 4)
        park.carousel(c, wood, red, white, gold, col,
                      {poleTop(2 * ci, 2 * cj), poleTop(2 * ci + 2, 2 * cj), poleTop(2 * ci, 2 * cj + 2),
                       poleTop(2 * ci + 2, 2 * cj + 2)});
      else
        park.tents(c, kind == 5 ? red : blue, kind == 5 ? white : yellow, wood, col);
    }

  // Bulbs: evenly spaced by arc length over all light segments.
  double total = 0;
  for (const LightSeg& l : park.segs) total += double(length(l.b - l.a));
  double spacing = total / double(bulbs);
  float edge = float(std::clamp(0.3 * spacing, 0.008, 0.15));
  // Regular tetrahedron template (circumradius edge * sqrt(3/8)), faces wound outwards.
  float r = edge * 0.6123724f / 1.7320508f;
  const Vec3 tv[4] = {Vec3(1, 1, 1) * r, Vec3(1, -1, -1) * r, Vec3(-1, 1, -1) * r, Vec3(-1, -1, 1) * r};
  uint32_t tf[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (int f = 0; f < 4; ++f) {
    Vec3 a = tv[tf[f][0]], b = tv[tf[f][1]], c = tv[tf[f][2]];
    if (dot(cross(b - a, c - a), a) < 0) std::swap(tf[f][1], tf[f][2]);  // outward = away from the centre
  }
  // Single-triangle template: horizontal, front facing down.
  float tr = edge * 0.57735f;
  Vec3 sv[3] = {Vec3(tr, 0, 0), Vec3(-0.5f * tr, 0, 0.8660254f * tr), Vec3(-0.5f * tr, 0, -0.8660254f * tr)};
  if (cross(sv[1] - sv[0], sv[2] - sv[0]).y > 0) std::swap(sv[1], sv[2]);

  size_t placed = 0, emitted = 0;
  // Bulb triangle j (of `emitters`, in order) emits when floor((j + 1) lit / emitters) steps up:
  // exactly `lit` of them, evenly spread.
  auto faceMaterial = [&](uint32_t m) {
    const bool on = (emitted + 1) * lit / emitters > emitted * lit / emitters;
    ++emitted;
    return on ? m : bulbOff;
  };
  auto put = [&](Vec3 c, uint32_t m) {
    uint32_t b = uint32_t(s.positions.size());
    if (tetra) {
      size_t faces = std::min<size_t>(4, emitters - emitted);
      for (const Vec3& v : tv) s.positions.push_back(c + v);
      for (size_t f = 0; f < faces; ++f)
        s.triangles.push_back({{b + tf[f][0], b + tf[f][1], b + tf[f][2]}, faceMaterial(m)});
    } else {
      for (const Vec3& v : sv) s.positions.push_back(c + v);
      s.triangles.push_back({{b, b + 1, b + 2}, faceMaterial(m)});
    }
    ++placed;
  };
  double next = 0.5 * spacing, start = 0;
  for (const LightSeg& l : park.segs) {
    double len = double(length(l.b - l.a));
    uint32_t k = 0;
    while (next < start + len && placed < bulbs) {
      float t = float((next - start) / len);
      uint32_t m = bulb0 + (l.pattern == kCycle ? l.colour + (k++ % 4) : l.colour) % 16;
      park.setGroup(l.group);  // the bulb moves with its segment's part
      put(l.a + (l.b - l.a) * t, m);
      next += spacing;
    }
    start += len;
  }
  park.setGroup(park.segs.back().group);
  while (placed < bulbs) put(park.segs.back().b, bulb0 + park.segs.back().colour % 16);  // rounding leftovers
  park.setGroup(-1);
  if (animate) animateGroups(s, park.triangleGroup, std::move(park.motions), park.pivots);

  // Elevated view from the south-west, over the park towards the Ferris wheel at the back.
  s.camera.position = {-0.25f * E, 10.0f + 0.15f * E, E + 18.0f + 0.2f * E};
  s.camera.target = {0.1f * E, 8.0f, -0.3f * E};
  s.camera.up = {0, 1, 0};
  s.camera.fovYDeg = 50.0f;
  s.camera.width = 640;
  s.camera.height = 360;
  return s;
}

}  // namespace restir
