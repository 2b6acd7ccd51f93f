// Built-in procedural scenes: they load through loadScene (which validates), have the
// emitter counts they claim, react to scene.emitters, are deterministic in scene.seed,
// have finite bounds, and their cameras look at them.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include "accel/ray_tracer.h"
#include "core/error.h"
#include "core/rng.h"
#include "core/sampling.h"
#include "lights/emitters.h"
#include "render/camera_model.h"
#include "render/gbuffer.h"
#include "scene/scene.h"
#include "schedules.h"

namespace restir {
namespace {

Scene build(const std::string& name, const std::map<std::string, std::string>& kv = {}) {
  Params p;
  for (const auto& [k, v] : kv) p.set(k, v);
  Scene s = loadScene(name, p);
  p.checkAllUsed();
  return s;
}

Vec3 faceNormal(const Scene& s, const Triangle& t) {
  Vec3 a = s.positions[t.v[0]], b = s.positions[t.v[1]], c = s.positions[t.v[2]];
  return normalize(cross(b - a, c - a));
}

/// The view direction points into the bounding sphere of the scene's bounds.
void expectCameraLooksAtBounds(const Scene& s) {
  Box b = s.bounds();
  ASSERT_FALSE(b.empty());
  EXPECT_TRUE(isFinite(b.lo) && isFinite(b.hi));
  Vec3 c = b.center();
  float r = 0.5f * length(b.diagonal());
  Vec3 toC = c - s.camera.position;
  float dist = length(toC);
  Vec3 dir = normalize(s.camera.target - s.camera.position);
  if (dist > r) {
    float angle = std::acos(std::clamp(dot(dir, toC / dist), -1.0f, 1.0f));
    EXPECT_LT(angle, std::asin(r / dist)) << s.name;
  }
  EXPECT_TRUE(b.contains(s.camera.target) || dist > r) << s.name;
  EXPECT_EQ(s.camera.width, 640);
  EXPECT_EQ(s.camera.height, 360);
}

void expectDeterministic(const std::string& name, std::map<std::string, std::string> kv = {}) {
  uint64_t a = build(name, kv).contentHash();
  uint64_t b = build(name, kv).contentHash();
  EXPECT_EQ(a, b) << name;
  kv["seed"] = "2";
  EXPECT_NE(a, build(name, kv).contentHash()) << name << ": another seed gives the same scene";
}

TEST(Scenes, AllRegistered) {
  auto names = builtinSceneNames();
  for (const char* n : {"cornell", "city", "mess", "monkey", "atrium", "fairground"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
}

TEST(Scenes, City) {
  Scene s = build("city");
  EXPECT_EQ(s.emissiveTriangleCount(), 24000u);
  EXPECT_GE(s.emissiveTriangleCount(), 20000u);
  EXPECT_GT(s.triangles.size(), s.emissiveTriangleCount());
  EXPECT_LE(s.materials.size(), 64u);
  expectCameraLooksAtBounds(s);
  // Windows face outwards horizontally, lamps face down.
  size_t down = 0;
  for (const Triangle& t : s.triangles)
    if (s.materials[t.material].emissive()) {
      Vec3 n = faceNormal(s, t);
      bool horizontal = std::fabs(n.y) < 1e-3f, isDown = n.y < -0.999f;
      EXPECT_TRUE(horizontal || isDown);
      down += isDown;
    }
  EXPECT_GT(down, 0u);
  EXPECT_EQ(build("city", {{"emitters", "5001"}}).emissiveTriangleCount(), 5001u);
  expectDeterministic("city", {{"emitters", "3000"}});
}

TEST(Scenes, Mess) {
  Scene s = build("mess");
  EXPECT_EQ(s.emissiveTriangleCount(), 6000u);
  EXPECT_GE(s.emissiveTriangleCount(), 5000u);
  expectCameraLooksAtBounds(s);
  size_t down = 0;
  for (const Triangle& t : s.triangles)
    if (s.materials[t.material].emissive()) down += faceNormal(s, t).y < 0;
  EXPECT_GT(down, s.emissiveTriangleCount() * 3 / 4);  // biased to face down
  EXPECT_EQ(build("mess", {{"emitters", "1234"}}).emissiveTriangleCount(), 1234u);
  expectDeterministic("mess");
}

TEST(Scenes, Monkey) {
  Scene s = build("monkey");
  EXPECT_EQ(s.emissiveTriangleCount(), 6u);
  EXPECT_GT(s.triangles.size(), 14842u);
  expectCameraLooksAtBounds(s);
  for (const Triangle& t : s.triangles)  // every light faces Suzanne (at about (0, 0.67, 0))
    if (s.materials[t.material].emissive()) {
      EXPECT_GT(dot(faceNormal(s, t), Vec3(0, 0.67f, 0) - s.positions[t.v[0]]), 0);
    }
  for (int n = 1; n <= 4; ++n)
    EXPECT_EQ(build("monkey", {{"emitters", std::to_string(n)}}).emissiveTriangleCount(), size_t(2 * n));
  Params bad;
  bad.set("emitters", "5");
  EXPECT_THROW(loadScene("monkey", bad), InputError);
  expectDeterministic("monkey");
}

TEST(Scenes, Atrium) {
  Scene s = build("atrium");
  EXPECT_EQ(s.emissiveTriangleCount(), 12u);
  EXPECT_GT(s.triangles.size(), 5000u);
  expectCameraLooksAtBounds(s);
  EXPECT_TRUE(s.bounds().contains(s.camera.position));  // inside the courtyard
  for (const Triangle& t : s.triangles)
    if (s.materials[t.material].emissive()) {
      EXPECT_LT(faceNormal(s, t).y, -0.999f);
    }
  EXPECT_EQ(build("atrium", {{"emitters", "1"}}).emissiveTriangleCount(), 2u);
  EXPECT_EQ(build("atrium", {{"emitters", "8"}}).emissiveTriangleCount(), 16u);
  expectDeterministic("atrium");
}

TEST(Scenes, Fairground) {
  Scene s = build("fairground", {{"emitters", "1000"}});
  EXPECT_EQ(s.emissiveTriangleCount(), 1000u);
  expectCameraLooksAtBounds(s);
  Scene t = build("fairground", {{"emitters", "20001"}});
  EXPECT_EQ(t.emissiveTriangleCount(), 20001u);
  EXPECT_EQ(build("fairground", {{"emitters", "20001"}, {"bulb", "triangle"}}).emissiveTriangleCount(), 20001u);
  expectDeterministic("fairground", {{"emitters", "1000"}});
  // `lit`: the same triangles and positions, `lit` of them emissive; all lit is the default scene.
  for (const char* bulb : {"tetrahedron", "triangle"}) {
    Scene all = build("fairground", {{"emitters", "20001"}, {"bulb", bulb}});
    Scene some = build("fairground", {{"emitters", "20001"}, {"bulb", bulb}, {"lit", "1003"}});
    EXPECT_EQ(some.emissiveTriangleCount(), 1003u);
    ASSERT_EQ(some.triangles.size(), all.triangles.size());
    ASSERT_EQ(some.positions.size(), all.positions.size());
    for (size_t v = 0; v < all.positions.size(); ++v)
      ASSERT_TRUE(some.positions[v].x == all.positions[v].x && some.positions[v].y == all.positions[v].y &&
                  some.positions[v].z == all.positions[v].z);
    size_t changed = 0;
    for (size_t t = 0; t < all.triangles.size(); ++t) {
      EXPECT_EQ(std::vector<uint32_t>(some.triangles[t].v, some.triangles[t].v + 3),
                std::vector<uint32_t>(all.triangles[t].v, all.triangles[t].v + 3));
      changed += some.triangles[t].material != all.triangles[t].material;
    }
    EXPECT_EQ(changed, 20001u - 1003u);
    EXPECT_EQ(build("fairground", {{"emitters", "20001"}, {"bulb", bulb}, {"lit", "20001"}}).contentHash(),
              all.contentHash());
  }
}

TEST(Scenes, BadKeysAreErrors) {
  Params p;
  p.set("emitters", "10");
  EXPECT_THROW(loadScene("fairground", p), InputError);  // below 1000
  Params q;
  q.set("bulb", "cube");
  EXPECT_THROW(loadScene("fairground", q), InputError);
  Params r;
  r.set("emitters", "1000");
  r.set("lit", "1001");
  EXPECT_THROW(loadScene("fairground", r), InputError);  // more lit than there are
}

// Manual timing, not an assertion: RESTIR_SCENE_TIMING=1 ./restir_tests --gtest_filter=*Timing*
TEST(Scenes, Timing) {
  if (!std::getenv("RESTIR_SCENE_TIMING")) GTEST_SKIP() << "set RESTIR_SCENE_TIMING=1 to print generation times";
  auto time = [](const std::string& name, std::map<std::string, std::string> kv) {
    auto t0 = std::chrono::steady_clock::now();
    Scene s = build(name, kv);
    double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%-11s %-22s %9zu triangles %9zu emissive %8.1f ms\n", name.c_str(),
                kv.empty() ? "(defaults)" : ("emitters=" + kv["emitters"]).c_str(), s.triangles.size(),
                s.emissiveTriangleCount(), ms);
  };
  for (const char* n : {"city", "mess", "monkey", "atrium", "fairground"}) time(n, {});
  time("fairground", {{"emitters", "1000000"}});
  time("fairground", {{"emitters", "4000000"}});
}

}  // namespace
}  // namespace restir

namespace {
/// A built-in scene with its default keys, its camera resized to w x h.
restir::Scene sceneAt(const char* name, int w, int h) {
  restir::Scene s = restir::build(name);
  s.camera.width = w;
  s.camera.height = h;
  return s;
}
}  // namespace

TEST(RayTracer, PacketHitsEqualSingleRays) {
  // intersect16 (Embree's packet traversal) must report intersect()'s hits for camera rays, full
  // and partial packets, in every built-in scene: bit for bit when both find the same triangle;
  // a different triangle only at a tie (shared edges, coplanar overlaps), at the same distance
  // to a few ulps, and for under 0.5% of the rays.
  using namespace restir;
  for (const char* name : {"city", "mess", "monkey", "atrium", "cornell"}) {
    Scene s = sceneAt(name, 320, 180);
    RayTracer tracer(s);
    CameraModel cam(s.camera);
    int hits = 0, rays = 0, ties = 0;
    for (int y = 0; y < 180; y += 4)
      for (int x = 0; x < 320; x += 4) {
        const int count = 1 + (x / 4 + y / 4) % 16;
        Vec3 dir[16];
        Hit h16[16];
        for (int i = 0; i < count; ++i) dir[i] = cam.direction(float(x + i % 4) + 0.3f, float(y + i / 4) + 0.7f);
        tracer.intersect16(cam.origin(), dir, count, h16);
        for (int i = 0; i < count; ++i) {
          Hit h = tracer.intersect(cam.origin(), dir[i]);
          ASSERT_EQ(h.valid(), h16[i].valid()) << name << " pixel " << x << "," << y << " ray " << i;
          if (!h.valid()) continue;
          ++hits;
          if (h.prim != h16[i].prim) {
            ++ties;
            ASSERT_NEAR(h.t, h16[i].t, 1e-6f * h.t) << name << " pixel " << x << "," << y << " ray " << i;
            continue;
          }
          ASSERT_EQ(h.t, h16[i].t) << name;
          ASSERT_EQ(h.u, h16[i].u) << name;
          ASSERT_EQ(h.v, h16[i].v) << name;
        }
        rays += count;
      }
    EXPECT_GT(hits, rays / 2) << name;  // the comparison covered hits, not only misses
    EXPECT_LT(ties, rays / 200) << name;
    std::printf("%s: %d rays, %d hits, %d ties resolved to another triangle\n", name, rays, hits, ties);
  }
}

TEST(RayTracer, PacketVisibilityEqualsSingleRays) {
  // visible16 must answer visible() for segments between random camera hits and random
  // points on the scenes' emitters (most of them in the sky or far away), any packet size.
  using namespace restir;
  for (const char* name : {"city", "mess", "monkey", "atrium", "cornell"}) {
    Scene s = sceneAt(name, 160, 90);
    RayTracer tracer(s);
    EmitterSet set(s);
    CameraModel cam(s.camera);
    int tested = 0, blocked = 0;
    for (int t = 0; t < 600; ++t) {
      Sampler rng(31, 0, uint64_t(t), 0);
      const int count = 1 + t % 16;
      Vec3 x[16], nx[16], y[16], ny[16];
      int n = 0;
      for (int i = 0; i < count; ++i) {
        Vec3 dir = cam.direction(160 * rng.next(), 90 * rng.next());
        Hit h = tracer.intersect(cam.origin(), dir);
        if (!h.valid()) continue;
        SurfacePoint sp = surfaceAt(s, h.prim, h.u, h.v, cam.origin(), dir, h.t);
        if (!sp.valid) continue;
        const Emitter& e = set.emitters[rng.nextIndex(uint32_t(set.size()))];
        x[n] = sp.x, nx[n] = sp.n, y[n] = e.point(sampleTriangleUniform(rng.next(), rng.next())), ny[n++] = e.n;
      }
      bool vis[16];
      tracer.visible16(x, nx, y, ny, n, vis);
      for (int i = 0; i < n; ++i) {
        ASSERT_EQ(vis[i], tracer.visible(x[i], nx[i], y[i], ny[i])) << name << " packet " << t << " ray " << i;
        blocked += !vis[i];
      }
      tested += n;
    }
    EXPECT_GT(tested, 2000) << name;
    EXPECT_GT(blocked, 0) << name;  // both answers occurred
    EXPECT_LT(blocked, tested) << name;
  }
}

TEST(RayTracer, EmittersAloneGiveTheFirstEmitterAlongTheRay) {
  // A tracer over the emitters alone (the BSDF rays of candidates.bsdf_rays=emitters) names the
  // scene's triangles; where the full scene's first hit is an emitter it finds the same one,
  // and every hit it finds is an emitter no nearer than the full scene's first hit.
  using namespace restir;
  for (const char* name : {"city", "mess", "cornell"}) {
    Scene s = sceneAt(name, 160, 90);
    RayTracer tracer(s);
    EmitterSet set(s);
    std::vector<char> keep(s.triangles.size(), 0);
    for (size_t t = 0; t < keep.size(); ++t) keep[t] = set.ofTriangle[t] >= 0;
    RayTracer emitters(s, keep);
    EXPECT_EQ(emitters.epsilon(), tracer.epsilon()) << name;
    CameraModel cam(s.camera);
    int direct = 0, behind = 0;
    for (int t = 0; t < 20000; ++t) {
      Sampler rng(37, 0, uint64_t(t), 0);
      const Vec3 dir = cam.direction(160 * rng.next(), 90 * rng.next());
      const Hit c = tracer.intersect(cam.origin(), dir);
      if (!c.valid()) continue;
      const SurfacePoint sp = surfaceAt(s, c.prim, c.u, c.v, cam.origin(), dir, c.t);
      if (!sp.valid) continue;
      const Vec3 o = sp.x + sp.n * tracer.epsilon(),
                 wi = Frame(sp.n).toWorld(sampleCosineHemisphere(rng.next(), rng.next()));
      const Hit a = tracer.intersect(o, wi), e = emitters.intersect(o, wi);
      if (e.valid()) {
        ASSERT_GE(set.ofTriangle[e.prim], 0) << name << " ray " << t;
        ASSERT_TRUE(a.valid()) << name << " ray " << t;
        ASSERT_GE(e.t, a.t * (1 - 1e-6f)) << name << " ray " << t;
      }
      if (a.valid() && set.ofTriangle[a.prim] >= 0) {
        ++direct;
        ASSERT_TRUE(e.valid()) << name << " ray " << t;
        if (e.prim != a.prim) {
          ASSERT_NEAR(e.t, a.t, 1e-6f * a.t) << name << " ray " << t;  // a tie
        }
      } else {
        behind += e.valid();
      }
    }
    EXPECT_GT(direct, 0) << name;  // both kinds of ray occurred
    EXPECT_GT(behind, 0) << name;
    std::printf("%s: %d rays hit an emitter first, %d an emitter behind something else\n", name, direct, behind);
  }
}

TEST(RayTracer, PacketGBufferEqualsSingleRayGBuffer) {
  // tracePrimary (4x4 packets) against one intersect() per pixel: the same pixels have a
  // surface, every surface point is the same point (to 1e-5 of the depth), and all of the
  // G-buffer is bit-identical except at ties (a shared edge, or coplanar overlapping faces,
  // which in atrium can carry different materials): under 0.5% of the pixels.
  using namespace restir;
  for (const char* name : {"city", "atrium", "cornell", "monkey"}) {
    Scene s = sceneAt(name, 400, 225);
    RayTracer tracer(s);
    GBuffer g;
    tracePrimary(s, tracer, s.camera, 7, 0, 0, true, g);
    auto same = [](Vec3 a, Vec3 b) { return a.x == b.x && a.y == b.y && a.z == b.z; };
    int exact = 0, valid = 0;
    for (int y = 0; y < s.camera.height; ++y)
      for (int x = 0; x < s.camera.width; ++x) {
        const size_t k = size_t(y) * size_t(s.camera.width) + size_t(x);
        Sampler rng(7, 0, k, streamSlot(0, Stream::Primary));
        float jx = rng.next(), jy = rng.next();
        Vec3 dir = g.camera.direction(float(x) + jx, float(y) + jy);
        Hit h = tracer.intersect(g.camera.origin(), dir);
        Vec3 refLe(0.0f);
        SurfacePoint ref =
            h.valid() ? surfaceAt(s, h.prim, h.u, h.v, g.camera.origin(), dir, h.t, &refLe) : SurfacePoint{};
        const SurfacePoint& sp = g.points[k];
        ASSERT_EQ(sp.valid, ref.valid) << name << " " << x << "," << y;
        if (!ref.valid) continue;
        ++valid;
        ASSERT_LE(length(sp.x - ref.x), 1e-5f * ref.depth) << name << " " << x << "," << y;
        exact += same(sp.x, ref.x) && same(sp.n, ref.n) && same(sp.albedo, ref.albedo) && same(g.emitted[k], refLe) &&
                 sp.depth == ref.depth;
      }
    EXPECT_GT(exact, valid - valid / 200) << name;
    std::printf("%s: %d of %d surface pixels bit-identical\n", name, exact, valid);
  }
}

TEST(GBuffer, SameWithAnyThreadsAndTiles) {
  // A packet's hits can differ with the rays that travel with it (a tie resolved to another
  // triangle, above: in atrium coplanar faces of different materials), so the G-buffer is the
  // same under every schedule only if every packet holds the same pixels however the tiles are
  // cut: one thread or all, TBB's auto partitioner, the simple one at every 1, 2 or 3 blocks.
  using namespace restir;
  for (const char* name : {"atrium", "city"}) {
    Scene s = sceneAt(name, 480, 270);
    RayTracer tracer(s);
    std::vector<GBuffer> g;
    forEachSchedule([&](const Schedule&) { tracePrimary(s, tracer, s.camera, 2, 0, 0, false, g.emplace_back()); });
    auto same = [](Vec3 a, Vec3 b) { return a.x == b.x && a.y == b.y && a.z == b.z; };
    for (size_t k = 1; k < g.size(); ++k)
      for (size_t p = 0; p < g[0].points.size(); ++p) {
        const SurfacePoint &a = g[0].points[p], &b = g[k].points[p];
        ASSERT_TRUE(a.valid == b.valid && same(a.x, b.x) && same(a.n, b.n) && same(a.albedo, b.albedo) &&
                    (a.depth == b.depth || !a.valid) && same(g[0].emitted[p], g[k].emitted[p]))
            << name << " threads " << kSchedules[k].threads << " grain " << kSchedules[k].grain << " pixel " << p;
      }
  }
}
