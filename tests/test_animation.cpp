// Animated scenes: keyframe interpolation against hand-computed poses, the JSON format and
// its errors, the instanced tracer against the same pose as plain triangles, the light BVH's
// three update forms against a brute-force R(x), and unbiased ReSTIR with moving emitters.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "lights/bvh_source.h"
#include "render/scene_motion.h"
#include "scene/mesh_builder.h"
#include "unbiased_harness.h"

namespace restir::test {

namespace {
void expectPoint(Vec3 got, Vec3 want, float tol = 1e-5f) {
  EXPECT_NEAR(got.x, want.x, tol);
  EXPECT_NEAR(got.y, want.y, tol);
  EXPECT_NEAR(got.z, want.z, tol);
}

/// Identity at t = 0; at t = 2 scale 3, 90 degrees about y, translation (2, 0, 0).
Animation twoKeys(Interpolation interpolation) {
  Animation a;
  a.interpolation = interpolation;
  Keyframe k0, k1;
  k1.time = 2;
  k1.scale = Vec3(3.0f);
  k1.rotation = Quat::axisAngle({0, 1, 0}, 90);
  k1.translation = {2, 0, 0};
  a.keys = {k0, k1};
  return a;
}
}  // namespace

TEST(Animation, LinearInterpolationMatchesHandComputedPoses) {
  const Animation a = twoKeys(Interpolation::Linear);
  const float c = std::sqrt(0.5f);
  // t = 1: scale 2, 45 degrees about y (x -> (cos, 0, -sin)), translation (1, 0, 0).
  expectPoint(a.at(1).point({1, 0, 0}), {1 + 2 * c, 0, -2 * c});
  expectPoint(a.at(1).point({0, 1, 0}), {1, 2, 0});
  // t = 0.5: scale 1.5, 22.5 degrees, translation (0.5, 0, 0).
  const float r = 22.5f * kPi / 180;
  expectPoint(a.at(0.5f).point({0, 0, 1}), {0.5f + 1.5f * std::sin(r), 0, 1.5f * std::cos(r)});
  // Held outside the keys: the first pose before, the last after.
  expectPoint(a.at(-1).point({1, 2, 3}), {1, 2, 3});
  expectPoint(a.at(5).point({1, 0, 0}), {2, 0, -3});
}

TEST(Animation, StepHoldsAndLoopWraps) {
  Animation a = twoKeys(Interpolation::Step);
  expectPoint(a.at(1.9f).point({1, 0, 0}), {1, 0, 0});
  expectPoint(a.at(2.0f).point({1, 0, 0}), {2, 0, -3});
  a.interpolation = Interpolation::Linear;
  a.loop = true;  // period 2: t = 5 is t = 1, t = -1 is t = 1 too
  const float c = std::sqrt(0.5f);
  expectPoint(a.at(5).point({1, 0, 0}), {1 + 2 * c, 0, -2 * c}, 1e-4f);
  expectPoint(a.at(-1).point({1, 0, 0}), {1 + 2 * c, 0, -2 * c}, 1e-4f);
}

TEST(Animation, SlerpTakesTheShorterArcAtConstantSpeed) {
  const Quat a = Quat::axisAngle({0, 0, 1}, 10), b = Quat::axisAngle({0, 0, 1}, 130);
  for (float s : {0.0f, 0.25f, 0.5f, 1.0f}) {
    const Vec3 p = slerp(a, b, s).matrix().point({1, 0, 0});
    const float deg = 10 + 120 * s;
    expectPoint(p, {std::cos(deg * kPi / 180), std::sin(deg * kPi / 180), 0});
  }
  // 350 degrees is -10: halfway from 0 is -5, not 175.
  const Vec3 p = slerp(Quat(), Quat::axisAngle({0, 0, 1}, 350), 0.5f).matrix().point({1, 0, 0});
  expectPoint(p, {std::cos(-5 * kPi / 180), std::sin(-5 * kPi / 180), 0});
}

TEST(Animation, StretchBoundsHoldTheSingularValues) {
  Animation a = twoKeys(Interpolation::Linear);
  a.parent = Affine::rotate({1, 2, 3}, 40) * Affine::scale({2, 0.5f, 1});
  float lo, hi;
  a.stretchBounds(lo, hi);
  EXPECT_LE(lo, 0.5f);  // 0.5 (parent) * 1 (first key)
  EXPECT_GE(lo, 0.5f * 0.999f);
  EXPECT_GE(hi, 6.0f);  // 2 (parent) * 3 (last key)
  EXPECT_LE(hi, 6.0f * 1.001f);
  for (float t : {0.0f, 0.7f, 1.3f, 2.0f}) {  // every pose stretches unit vectors within [lo, hi]
    const Affine m = a.at(t);
    for (Vec3 v : {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1), normalize(Vec3(1, -2, 0.5f))}) {
      const float len = length(m.vector(v));
      EXPECT_GE(len, lo);
      EXPECT_LE(len, hi);
    }
  }
}

namespace {
namespace fs = std::filesystem;
/// Writes a JSON scene (and the quad.obj it names) to a temporary directory; returns its path.
std::string writeScene(const std::string& name, const std::string& json) {
  const fs::path dir = fs::temp_directory_path() / "restir_animation_test";
  fs::create_directories(dir);
  fs::copy_file(std::string(RESTIR_SOURCE_DIR) + "/tests/data/loaders/quad.obj", dir / "quad.obj",
                fs::copy_options::overwrite_existing);
  fs::copy_file(std::string(RESTIR_SOURCE_DIR) + "/tests/data/loaders/quad.mtl", dir / "quad.mtl",
                fs::copy_options::overwrite_existing);
  fs::copy_file(std::string(RESTIR_SOURCE_DIR) + "/tests/data/loaders/checker.png", dir / "checker.png",
                fs::copy_options::overwrite_existing);
  std::ofstream(dir / name) << json;
  return (dir / name).string();
}
std::string errorOf(const std::string& path) {
  try {
    Params p;
    loadScene(path, p);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Animation, JsonSceneMovesTheMeshAfterItsTransform) {
  const std::string path = writeScene("moving.json", R"({"meshes": [
    {"builtin": "cornell"},
    {"file": "quad.obj", "transform": {"translate": [1, 0, 0]},
     "animation": {"keyframes": [{"time": 0}, {"time": 1, "translate": [0, 2, 0], "rotate": {"axis": [0, 0, 1], "deg": 90}}]}}
  ]})");
  Params p;
  Scene s = loadScene(path, p);
  ASSERT_EQ(s.animations.size(), 1u);
  const Animation& a = s.animations[0];
  const Scene quad = loadObj(std::filesystem::path(path).parent_path() / "quad.obj");
  EXPECT_EQ(a.vertexCount, quad.positions.size());
  EXPECT_EQ(a.triangleCount, quad.triangles.size());
  EXPECT_EQ(a.firstTriangle + a.triangleCount, s.triangles.size());
  // Time 0: the transform alone; the quad's vertex (1, 1, 0) is at (2, 1, 0).
  uint32_t v = a.firstVertex;
  while (v < a.firstVertex + a.vertexCount && length(s.positions[v] - Vec3(2, 1, 0)) > 1e-6f) ++v;
  ASSERT_LT(v, a.firstVertex + a.vertexCount) << "no vertex at (2, 1, 0)";
  // Time 1: rotated about z (x -> y, y -> -x), then up by 2: (2, 1, 0) -> (-1, 2, 0) + (0, 2, 0).
  poseScene(s, 1.0f);
  expectPoint(s.positions[v], {-1, 4, 0});
  poseScene(s, 0.5f);  // 45 degrees, up by 1
  const float c = std::sqrt(0.5f);
  expectPoint(s.positions[v], {2 * c - c, 2 * c + c + 1, 0});
  // The emitter (the lamp quad) follows, its id unchanged.
  Params p0;
  Scene s0 = loadScene(path, p0);
  EmitterSet e0(s0), e1(s);
  ASSERT_EQ(e0.size(), e1.size());
  EXPECT_EQ(e0.triangle, e1.triangle);
}

TEST(Animation, GltfNodeAnimationMovesTheMeshesBelowTheNode) {
  // tests/data/loaders/animated.gltf: node 1 moves (translation (0, 1, 0) -> (1, 1, 0) over
  // 0..1 s, rotation 0 -> 90 degrees about y over 0..2 s); its child offsets the lamp by
  // (0, 0.5, 0); the floor stays.
  Scene s = loadGltf(std::string(RESTIR_SOURCE_DIR) + "/tests/data/loaders/animated.gltf");
  ASSERT_EQ(s.animations.size(), 1u);
  const Animation& a = s.animations[0];
  EXPECT_EQ(a.triangleCount, 1u);
  EXPECT_EQ(a.keys.size(), 3u);          // the union of the channels' times: 0, 1, 2
  const uint32_t v = a.firstVertex + 1;  // the lamp's vertex (0.5, 0, 0)
  expectPoint(s.positions[v], {0.5f, 1.5f, 0});
  const float c = std::sqrt(0.5f);
  poseScene(s, 1.0f);  // 45 degrees, at (1, 1, 0)
  expectPoint(s.positions[v], {1 + 0.5f * c, 1.5f, -0.5f * c});
  poseScene(s, 2.0f);  // 90 degrees, the translation held
  expectPoint(s.positions[v], {1, 1.5f, -0.5f});
  poseScene(s, 0.5f);  // 22.5 degrees, halfway along the translation
  const float r = 22.5f * kPi / 180;
  expectPoint(s.positions[v], {0.5f + 0.5f * std::cos(r), 1.5f, -0.5f * std::sin(r)});
  // The floor did not move.
  expectPoint(s.positions[0], {-2, 0, -2});
  EmitterSet e(s);
  EXPECT_EQ(e.size(), 1u);
  EXPECT_EQ(e.animationOf[0], 0);
}

TEST(Animation, CityCarsDriveAlongTheStreetsWithTheirLights) {
  Params keys;
  keys.set("emitters", "500");
  keys.set("cars", "3");
  Scene s = loadScene("city", keys);
  ASSERT_EQ(s.animations.size(), 3u);
  EmitterSet e0(s);
  EXPECT_EQ(e0.size(), 500u + 3 * 8);
  Scene later = s;
  poseScene(later, 0.5f);
  EmitterSet e1(later);
  for (size_t e = 0; e < e0.size(); ++e) {
    const Vec3 d = e1.emitters[e].p0 - e0.emitters[e].p0;
    if (e0.animationOf[e] < 0) {
      EXPECT_EQ(length(d), 0.0f);
      continue;
    }
    // Half a second at 10-16 m/s along one axis (or a wrap back to the start of the street).
    EXPECT_EQ(d.y, 0.0f);
    EXPECT_TRUE((d.x == 0) != (d.z == 0)) << "emitter " << e;
    const float dist = std::fabs(d.x + d.z);
    EXPECT_TRUE((dist > 4.9f && dist < 8.1f) || dist > 100.0f) << "emitter " << e << " moved " << dist;
  }
}

TEST(Animation, BadAnimationDataIsAClearError) {
  const std::string head = R"({"meshes": [{"file": "quad.obj", "animation": )";
  struct Case {
    std::string animation, expect;
  };
  for (const Case& c : std::vector<Case>{
           {R"({"keyframes": [{"time": 1}, {"time": 1}]})", "meshes[0].animation.keyframes[1].time"},
           {R"({"keyframes": [{"time": 0, "scale": 0}]})", "keyframes[0].scale: must be positive"},
           {R"({"keyframes": [{"scale": 2}]})", "keyframes[0]: missing required key 'time'"},
           {R"({"keyframes": []})", "expected a non-empty array"},
           {R"({"keyframes": [{"time": 0}], "interpolation": "cubic"})", "interpolation"},
           {R"({"keyframes": [{"time": 0, "spin": 3}]})", "unknown key 'spin'"},
           {R"({"keyframes": [{"time": 0, "rotate": {"axis": [0, 0, 0], "deg": 3}}]})", "axis must not be zero"},
           {R"({"keyframes": [{"time": 0}], "loop": 1})", "loop"},
       }) {
    const std::string path = writeScene("bad.json", head + c.animation + "}]}");
    const std::string err = errorOf(path);
    EXPECT_NE(err.find("bad.json"), std::string::npos) << err;
    EXPECT_NE(err.find(c.expect), std::string::npos) << c.animation << " gave: " << err;
  }
}

namespace {}  // namespace
/// Cornell with six small lamps (two-sided quads) that move: across, turning, growing.
Scene movingLampsX(int w, int h, bool scale, bool rotate) {
  Scene s = loadBuiltin("cornell", {}, w, h);
  std::vector<int32_t> group(s.triangles.size(), -1);
  std::vector<Animation> motions;
  std::vector<Vec3> pivots;
  for (int i = 0; i < 6; ++i) {
    const uint32_t m = addMaterial(s, "lamp" + std::to_string(i), {0.5f, 0.5f, 0.5f},
                                   Vec3(4.0f + float(i), 3.0f, 8.0f - float(i)), true);
    const Vec3 c{-0.6f + 0.24f * float(i), 0.3f + 0.08f * float(i), -0.2f + 0.1f * float(i % 3)};
    const float r = 0.06f;
    addQuad(s, c + Vec3(-r, 0, -r), c + Vec3(r, 0, -r), c + Vec3(r, 0, r), c + Vec3(-r, 0, r), m);
    group.resize(s.triangles.size(), int32_t(i));
    Animation a;
    Keyframe k0, k1;
    k1.time = 1;
    k1.translation = {0.3f * std::cos(float(i)), -0.2f, 0.2f * std::sin(float(i))};
    if (rotate) k1.rotation = Quat::axisAngle({float(i % 2), 1, 0.5f}, 40.0f + 10.0f * float(i));
    if (scale) k1.scale = Vec3(1.0f + 0.15f * float(i % 3), 1.0f, 1.0f + 0.1f * float(i));  // areas change
    a.keys = {k0, k1};
    motions.push_back(a);
    pivots.push_back(c);
  }
  animateGroups(s, group, std::move(motions), pivots);
  s.name = "moving_lamps";
  return s;
}
namespace {
Scene movingLamps(int w, int h) { return movingLampsX(w, h, true, true); }
}  // namespace

TEST(Animation, InstancedTracerHitsWhatTheStaticPoseHits) {
  Scene s = movingLamps(32, 32);
  RayTracer tracer(s);
  EmitterSet emitters(s);
  SceneMotion motion(s, tracer, emitters, 10.0, 0.0);
  // The same over the emitters alone (candidates.bsdf_rays=emitters), moved by update().
  std::vector<char> keep(s.triangles.size(), 0);
  for (size_t t = 0; t < keep.size(); ++t) keep[t] = emitters.ofTriangle[t] >= 0;
  RayTracer lamps(s, keep);
  for (uint32_t f : {0u, 3u, 7u}) {
    motion.pose(f);
    lamps.update(s);
    Scene still = s;
    still.animations.clear();
    RayTracer plain(still), plainLamps(still, keep);
    EmitterSet plainEmitters(still);
    ASSERT_EQ(plainEmitters.size(), emitters.size());
    for (size_t e = 0; e < emitters.size(); ++e) {
      expectPoint(emitters.emitters[e].p0, plainEmitters.emitters[e].p0, 0);
      EXPECT_EQ(emitters.emitters[e].area(), plainEmitters.emitters[e].area());
    }
    int hits = 0, lampHits = 0, lampRays = 0;
    Sampler rng(7, f, 0, 0);
    for (int i = 0; i < 4000; ++i) {
      const Vec3 o{rng.next() * 1.6f - 0.8f, rng.next() * 1.6f - 0.8f, 0.9f};
      const Vec3 d = normalize(Vec3(rng.next() - 0.5f, rng.next() - 0.5f, -1.0f));
      const Hit a = tracer.intersect(o, d), b = plain.intersect(o, d);
      const Hit la = lamps.intersect(o, d), lb = plainLamps.intersect(o, d);
      ASSERT_EQ(la.valid(), lb.valid()) << "frame " << f;
      if (la.valid()) {
        EXPECT_GE(emitters.ofTriangle[la.prim], 0);
        EXPECT_NEAR(la.t, lb.t, 1e-4f * lb.t) << "frame " << f;
        lampRays += emitters.ofTriangle[la.prim] >= 0 && s.materials[s.triangles[la.prim].material].twoSided;
      }
      ASSERT_EQ(a.valid(), b.valid());
      if (!a.valid()) continue;
      ++hits;
      // The same triangle, but for rays through an edge (the two tracers round differently).
      if (a.prim != b.prim) {
        EXPECT_NEAR(a.t, b.t, 1e-4f * b.t) << "frame " << f;
        continue;
      }
      EXPECT_NEAR(a.t, b.t, 1e-4f * b.t);
      lampHits += emitters.ofTriangle[a.prim] >= 0 && s.materials[s.triangles[a.prim].material].twoSided;
    }
    EXPECT_GT(hits, 3000);
    EXPECT_GT(lampHits, 0) << "frame " << f << ": no ray hit a moving lamp";
    EXPECT_GE(lampRays, lampHits) << "frame " << f;  // no lamp lost where nothing is in front
  }
}

// R(x) of refit and two-level equals a rebuild's, and a brute-force test of every box.
TEST(Animation, BvhUpdatesGiveTheRebuildsRelevantSet) {
  Params keys;
  keys.set("animate", "true");
  keys.set("emitters", "2000");
  Scene s = loadScene("fairground", keys);
  s.camera.width = 16, s.camera.height = 9;
  RayTracer tracer(s);
  EmitterSet emitters(s);
  SceneMotion motion(s, tracer, emitters, 2.0, 0.0);
  auto make = [&](const char* update) {
    Params p;
    p.set("bvh.update", update);
    p.set("bvh.threshold", "0.001");  // large boxes: many overlaps
    return makeBvhSource(emitters, tracer, p);
  };
  BvhSource rebuild = make("rebuild"), refit = make("refit"), twoLevel = make("two-level");
  const Box bounds = s.bounds();
  for (uint32_t f = 0; f < 4; ++f) {
    if (f > 0) {
      ASSERT_TRUE(motion.pose(f));
      rebuild.update(), refit.update(), twoLevel.update();
    }
    BvhSource::Scratch a, b, c;
    Sampler rng(11, f, 0, 0);
    size_t nonEmpty = 0;
    for (int i = 0; i < 3000; ++i) {
      SurfacePoint sp;
      sp.valid = true;
      sp.n = {0, 1, 0};
      for (int k = 0; k < 3; ++k) sp.x[k] = bounds.lo[k] + rng.next() * (bounds.hi[k] - bounds.lo[k]);
      sp.x.y = bounds.lo.y + rng.next() * 12.0f;  // near the ground, where the lights are
      const auto la = rebuild.prepare(sp, a), lb = refit.prepare(sp, b), lc = twoLevel.prepare(sp, c);
      std::vector<uint32_t> brute;
      for (uint32_t e = 0; e < emitters.size(); ++e)
        if (rebuild.boxes()[e].contains(sp.x)) brute.push_back(e);
      const std::vector<uint32_t> ra(la.relevant, la.relevant + la.count), rb(lb.relevant, lb.relevant + lb.count),
          rc(lc.relevant, lc.relevant + lc.count);
      ASSERT_EQ(ra, brute) << "frame " << f << " point " << i;
      ASSERT_EQ(rb, brute) << "refit, frame " << f << " point " << i;
      ASSERT_EQ(rc, brute) << "two-level, frame " << f << " point " << i;
      nonEmpty += brute.empty() ? 0 : 1;
    }
    EXPECT_GT(nonEmpty, 300u) << "the points must test non-empty sets";
    // The boxes moved with their emitters: a box of a moving emitter at frame f > 0 differs
    // from frame 0's.
  }
}

// The BVH source's small-set path (at most 64 emitters: every box tested, per-thread tables kept
// from point to point) follows moving emitters: after each update() the same R(x), emitters and
// pmfs as the general path, with the power fallback, whose pmfs move with the emitters, and the
// scratches made anew after each update (as the estimators make them).
TEST(Animation, BvhSmallSetFollowsMovingEmitters) {
  const std::string path = writeScene("moving_small.json", R"({"meshes": [
    {"builtin": "cornell"},
    {"file": "quad.obj", "transform": {"translate": [0.5, 0.5, 0.5], "scale": 0.2},
     "animation": {"keyframes": [{"time": 0}, {"time": 1, "translate": [0, 1, 0], "scale": 3}]}}
  ]})");
  Params p;
  Scene s = loadScene(path, p);
  RayTracer tracer(s);
  EmitterSet emitters(s);
  ASSERT_LE(emitters.size(), BvhSource::kSmallSet);
  SceneMotion motion(s, tracer, emitters, 4.0, 0.0);
  auto make = [&](const char* small, const char* threshold) {
    Params keys;
    keys.set("bvh.mode", "adaptive");
    keys.set("bvh.fallback", "power");
    keys.set("bvh.threshold", threshold);
    keys.set("bvh.small", small);
    return makeBvhSource(emitters, tracer, keys);
  };
  // Small boxes, and boxes that hold the whole scene (R(x) the same everywhere).
  BvhSource small = make("true", "0.1"), general = make("false", "0.1");
  BvhSource allSmall = make("true", "1e-6"), allGeneral = make("false", "1e-6");
  const Box bounds = s.bounds();
  for (uint32_t f = 0; f < 4; ++f) {
    if (f > 0) {
      ASSERT_TRUE(motion.pose(f));
      small.update(), general.update(), allSmall.update(), allGeneral.update();
    }
    BvhSource::Scratch a, b, c, d;
    Sampler rng(12, f, 0, 0);
    for (int i = 0; i < 300; ++i) {
      SurfacePoint sp;
      sp.valid = true;
      sp.n = {0, 1, 0};
      for (int k = 0; k < 3; ++k) sp.x[k] = bounds.lo[k] + rng.next() * (bounds.hi[k] - bounds.lo[k]);
      constexpr uint32_t M = 32;
      float u[M];
      for (float& v : u) v = rng.next();
      auto expectSame = [&](const BvhSource& one, BvhSource::Scratch& sa, const BvhSource& other,
                            BvhSource::Scratch& sb) {
        const auto la = one.prepare(sp, sa), lb = other.prepare(sp, sb);
        ASSERT_EQ(std::vector<uint32_t>(la.relevant, la.relevant + la.count),
                  std::vector<uint32_t>(lb.relevant, lb.relevant + lb.count))
            << "frame " << f << " point " << i;
        float pa[M], pb[M];
        uint32_t ea[M], eb[M];
        one.sampleBlock(la, 0, M, u, int(M), ea, pa);
        other.sampleBlock(lb, 0, M, u, int(M), eb, pb);
        for (uint32_t j = 0; j < M; ++j) {
          ASSERT_EQ(ea[j], eb[j]) << "frame " << f << " point " << i;
          ASSERT_EQ(pa[j], pb[j]) << "frame " << f << " point " << i;
          ASSERT_EQ(pa[j], other.pmf(lb, ea[j], M));
        }
      };
      expectSame(small, a, general, b);
      expectSame(allSmall, c, allGeneral, d);
    }
  }
}

TEST(Unbiased, MovingLights) {
  // Six lamps move, turn and grow over four frames (0.2 s apart): temporal reuse reads its
  // history's targets with the previous frame's emitters and the history's W takes the area
  // Jacobian; the last frame must be unbiased against the reference of its own pose. Either
  // omission fails here (history targets from this frame's emitters: pixels at |t| 6.0 with the
  // balance heuristic; no Jacobian: many pixels). The run distribution has a heavy right tail
  // (over 1536 seeds of the balance heuristic at 3 fps, two runs at +7 and +5 sigma of the
  // image mean; seeds 1..1536 gave image t +3.5, seeds 100001..101536 gave -0.35), so 768 runs
  // (with 384, the tiles case's heaviest pixel reached |t| 5.45 over seeds 1..384 where seeds
  // from 100001 and from 200001 gave at most 3.2 and 4.0: a tail, not a bias).
  const Scene s = movingLamps(16, 16);
  const double fps = 5;
  for (const UnbiasedCase& c : std::vector<UnbiasedCase>{
           {"restir", {"reuse.weights=unbiased"}, true},
           {"restir", {"reuse.weights=pairwise"}, true},
           {"restir", {"reuse.weights=pairwise", "candidates.source=tree"}, true},
           {"restir", {"reuse.weights=pairwise", "candidates.source=power"}, true},  // areas change: a new table
           {"restir-bvh", {"bvh.mode=defensive", "reuse.weights=unbiased", "bvh.update=two-level"}, true},
           // BSDF candidates against moving emitters, with the history (which holds them, with
           // the shared weights: candidates.bsdf_reuse=shared) moved into the new frame (pixel by
           // pixel); light tiles remade from the new areas.
           {"restir-bvh", {"bvh.mode=defensive", "candidates.bsdf=4", "reuse.weights=pairwise"}, true},
           // The same with the BSDF rays against the moving emitters alone (their own tracer).
           {"restir-bvh",
            {"bvh.mode=defensive", "candidates.bsdf=4", "reuse.weights=pairwise", "candidates.bsdf_rays=emitters"},
            true},
           {"restir-bvh",
            {"bvh.mode=defensive", "bvh.fallback=tiles", "tiles.size=16", "reuse.weights=pairwise"},
            true},
           {"ris", {}, true},
           {"restir", {"reuse.weights=biased"}, false},  // measured and printed
       })
    testAgainstReference(s, c, 768, 4, 8192, 0, fps);
}

}  // namespace restir::test
