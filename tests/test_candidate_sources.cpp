// The candidate sources beyond uniform and power: for each, the pmf against its frequencies
// (chi-square) at points of real scenes, the pmfs summing to one, zero only where no emitter
// point can light the point, and the unbiasedness of `ris` and unbiased `restir` with it.
#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "lights/bvh_source.h"
#include "lights/grid_source.h"
#include "lights/tile_source.h"
#include "lights/tree_source.h"
#include "render/scene_motion.h"
#include "unbiased_harness.h"

using namespace restir;
using namespace restir::test;

namespace {
/// Shading points near a scene's emitters and surfaces: positions around emitter centroids
/// (some in front, some behind, some far), random unit normals.
std::vector<SurfacePoint> pointsNear(const EmitterSet& set, int count, uint64_t seed, float spread) {
  std::vector<SurfacePoint> out;
  for (int k = 0; k < count; ++k) {
    Sampler rng(seed, 0, uint64_t(k), 0);
    const Emitter& e = set.emitters[rng.nextIndex(uint32_t(set.size()))];
    SurfacePoint sp;
    sp.valid = true;
    sp.x = e.point({1.0f / 3, 1.0f / 3}) +
           Vec3(rng.next() - 0.5f, rng.next() - 0.5f, rng.next() - 0.5f) * (2 * spread * (k % 3 == 0 ? 8 : 1));
    sp.n = normalize(Vec3(rng.next() - 0.5f, rng.next() - 0.5f, rng.next() - 0.5f));
    sp.albedo = Vec3(0.5f);
    out.push_back(sp);
  }
  return out;
}

/// `fairground` with 2,000 emitters, animated: the scene, its tracer and emitters, and the
/// motion that poses them.
struct MovingFairground {
  Params keys = [] {
    Params k;
    k.set("animate", "true");
    k.set("emitters", "2000");
    return k;
  }();
  Scene s = loadScene("fairground", keys);
  RayTracer tracer{s};
  EmitterSet set{s};
  SceneMotion motion{s, tracer, set, 2.0, 0.0};
};

struct SceneCase {
  const char* name;
  std::vector<std::pair<std::string, std::string>> keys;
  float spread;
};
const std::vector<SceneCase>& sourceScenes() {
  static const std::vector<SceneCase> c = {
      {"cornell", {}, 0.5f}, {"mess", {{"emitters", "300"}}, 1.0f}, {"city", {{"emitters", "1500"}}, 3.0f}};
  return c;
}
}  // namespace

namespace {
// Every node bounds the emitters below it: their vertices in its box, their normals in its cone
// (with rounding), two-sided if one of them is, its power their sum; every emitter in one leaf.
void expectNodesBoundTheirEmitters(const LightTree& tree, const EmitterSet& set) {
  const auto& nodes = tree.nodes();
  ASSERT_EQ(nodes.size(), 2 * set.size() - 1);
  std::vector<int> seen(set.size(), 0);
  std::vector<double> phi(nodes.size(), 0.0);
  for (uint32_t i = 0; i < nodes.size(); ++i) {
    if (!nodes[i].leaf()) continue;
    const uint32_t e = nodes[i].second;
    ++seen[e];
    const Emitter& em = set.emitters[e];
    for (uint32_t a = i; a != UINT32_MAX; a = nodes[a].parent) {
      const LightTreeNode& n = nodes[a];
      for (Vec3 v : {em.p0, em.p0 + em.e1, em.p0 + em.e2})
        for (int c = 0; c < 3; ++c) ASSERT_TRUE(n.lo[c] <= v[c] && v[c] <= n.hi[c]) << "node " << a << " emitter " << e;
      const double theta = std::acos(std::clamp(double(n.cosO), -1.0, 1.0));
      const double angle = std::acos(std::clamp(double(dot(n.w, em.n)), -1.0, 1.0));
      ASSERT_LE(angle, theta + 1e-3) << "node " << a << " emitter " << e;
      ASSERT_TRUE(!em.twoSided() || (n.flags & LightTreeNode::kTwoSided)) << "node " << a;
      phi[a] += em.power();
    }
  }
  for (size_t e = 0; e < seen.size(); ++e) ASSERT_EQ(seen[e], 1) << "emitter " << e << " not in exactly one leaf";
  for (uint32_t i = 0; i < nodes.size(); ++i) {
    EXPECT_NEAR(nodes[i].phi, phi[i], 1e-4 * phi[i]) << "node " << i;
    if (nodes[i].leaf()) continue;
    EXPECT_EQ(nodes[i + 1].parent, i);
    EXPECT_EQ(nodes[nodes[i].second].parent, i);
  }
}
}  // namespace

TEST(TreeSource, NodesBoundTheirEmitters) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 8, 8);
  EmitterSet set(s);
  expectNodesBoundTheirEmitters(LightTree(set), set);
}

TEST(TreeSource, PmfMatchesFrequencies) {
  int tests = 0;
  for (int cut : {0, 8, 32})
    for (const SceneCase& c : sourceScenes()) {
      Scene s = loadBuiltin(c.name, c.keys, 8, 8);
      EmitterSet set(s);
      TreeSource tree(set, cut);
      for (const SurfacePoint& sp : pointsNear(set, 4, 17, c.spread)) {
        SCOPED_TRACE(std::string(c.name) + " cut " + std::to_string(cut) + " point " + std::to_string(tests));
        checkSourcePmf(tree, set.size(), sp, 32, 200000, sidak(kAlpha, 36), 300 + uint64_t(tests++));
      }
    }
}

/// Unbiasedness's condition: wherever a point of an emitter lights x (a positive unshadowed
/// contribution, 16 emitter points tried), the emitter's pmf is positive. Returns how many
/// tested emitters have pmf 0 (those that provably cannot light).
template <CandidateSource S>
int expectPositiveWhereLight(const S& source, const EmitterSet& set, const std::vector<SurfacePoint>& points,
                             const std::string& what) {
  typename S::Scratch scratch;
  int lit = 0, cut = 0;
  for (const SurfacePoint& sp : points) {
    const typename S::Local l = source.prepare(sp, scratch);
    for (uint32_t e = 0; e < set.size(); e += 1 + uint32_t(set.size() / 200)) {
      const float p = source.pmf(l, e, 32);
      bool anyLight = false;
      for (int k = 0; k < 16 && !anyLight; ++k) {
        Sampler rng(99, uint32_t(e), uint64_t(k), 0);
        const Vec2 b = sampleTriangleUniform(rng.next(), rng.next());
        anyLight = maxComponent(unshadowedContribution(sp, set.emitters[e], set.emitters[e].point(b))) > 0;
      }
      if (anyLight) {
        ++lit;
        EXPECT_GT(p, 0.0f) << what << ": emitter " << e << " lights the point but has pmf 0";
        if (!(p > 0)) return cut;
      } else {
        cut += p == 0 ? 1 : 0;
      }
    }
  }
  EXPECT_GT(lit, 100) << what;
  return cut;
}

// The tree cuts only what provably cannot light, and does cut (cornell's two emitters share the
// root: where neither can light, both keep their power's share).
TEST(TreeSource, ZeroOnlyWhereNoEmitterPointLights) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = loadBuiltin(c.name, c.keys, 8, 8);
    EmitterSet set(s);
    for (int cutSize : {0, 32}) {
      const int cut = expectPositiveWhereLight(TreeSource(set, cutSize), set, pointsNear(set, 300, 23, c.spread),
                                               std::string(c.name) + " cut " + std::to_string(cutSize));
      if (set.size() > 2) {
        EXPECT_GT(cut, 0) << c.name << ": the tree should cut some emitters that cannot light";
      }
    }
  }
}

// Moving lights: the refit tree (tree.update=refit) bounds the emitters at their new places,
// samples as its pmf says, and cuts only what cannot light.
TEST(TreeSource, RefitFollowsMovingEmitters) {
  MovingFairground m;
  EmitterSet& set = m.set;
  SceneMotion& motion = m.motion;
  for (int cut : {0, 32}) {
    TreeSource tree(set, cut, TreeSource::Update::Refit);
    ASSERT_TRUE(motion.pose(uint32_t(7 + cut)));  // 3.5 s, 19.5 s: every part has moved
    tree.update();
    expectNodesBoundTheirEmitters(tree.tree(), set);
    int k = 0;
    for (const SurfacePoint& sp : pointsNear(set, 3, 29, 3.0f)) {
      SCOPED_TRACE("cut " + std::to_string(cut) + " point " + std::to_string(k));
      checkSourcePmf(tree, set.size(), sp, 32, 200000, sidak(kAlpha, 6), 900 + uint64_t(k++));
    }
    const int cutAway = expectPositiveWhereLight(tree, set, pointsNear(set, 200, 31, 3.0f), "refit");
    EXPECT_GT(cutAway, 0);
  }
}

TEST(TreeSource, UnbiasedInRisAndRestir) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = c.keys.empty() ? loadBuiltin(c.name, {}, 16, 16) : loadBuiltin(c.name, c.keys, 24, 14);
    for (const UnbiasedCase& u :
         {UnbiasedCase{"ris", {"candidates.source=tree"}, true},
          UnbiasedCase{"ris", {"candidates.source=tree", "tree.cut=0"}, true},
          UnbiasedCase{"restir", {"candidates.source=tree", "tree.cut=0", "reuse.weights=pairwise"}, true},
          UnbiasedCase{"restir", {"candidates.source=tree", "reuse.weights=unbiased"}, true},
          UnbiasedCase{"restir", {"candidates.source=tree", "reuse.weights=pairwise"}, true}})
      testAgainstReference(s, u, 96, 3, 8192);
  }
}

TEST(GridSource, PmfMatchesFrequencies) {
  int tests = 0;
  for (const SceneCase& c : sourceScenes()) {
    Scene s = loadBuiltin(c.name, c.keys, 8, 8);
    EmitterSet set(s);
    const GridSource grid(set, 0.0, 16);
    for (const SurfacePoint& sp : pointsNear(set, 4, 29, c.spread)) {
      SCOPED_TRACE(std::string(c.name) + " point " + std::to_string(tests));
      checkSourcePmf(grid, set.size(), sp, 32, 200000, sidak(kAlpha, 12), 500 + uint64_t(tests++));
    }
  }
}

// A cell's distribution serves every point of the cell and every normal of its direction: an
// emitter that can light any of them keeps a positive pmf there. Coarse cells, so that many of
// the points share one.
TEST(GridSource, ZeroOnlyWhereNoEmitterPointLights) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = loadBuiltin(c.name, c.keys, 8, 8);
    EmitterSet set(s);
    const GridSource grid(set, c.spread, 8);
    const int cut = expectPositiveWhereLight(grid, set, pointsNear(set, 400, 31, c.spread), c.name);
    if (set.size() > 2) {
      EXPECT_GT(cut, 0) << c.name << ": the grid should cut some emitters that cannot light";
    }
  }
}

// A cell's distribution is a function of the cell: another grid, whose cells were made in
// another order, gives the same pmf (the image cannot depend on which thread made a cell first).
TEST(GridSource, CellsDoNotDependOnTheOrderTheyWereMade) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 8, 8);
  EmitterSet set(s);
  const GridSource warm(set, 0.0, 16), cold(set, 0.0, 16);
  const auto points = pointsNear(set, 3000, 37, 3.0f);
  GridSource::Scratch a, b;
  for (const SurfacePoint& sp : points) warm.prepare(sp, a);
  for (size_t k = points.size(); k-- > 0;) {
    if (k % 97 != 0) continue;
    const GridSource::Local la = warm.prepare(points[k], a), lb = cold.prepare(points[k], b);
    for (uint32_t e = 0; e < set.size(); e += 7) ASSERT_EQ(warm.pmf(la, e, 32), cold.pmf(lb, e, 32)) << k << " " << e;
  }
}

TEST(GridSource, UnbiasedInRisAndRestir) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = c.keys.empty() ? loadBuiltin(c.name, {}, 16, 16) : loadBuiltin(c.name, c.keys, 24, 14);
    for (const UnbiasedCase& u : {UnbiasedCase{"ris", {"candidates.source=grid"}, true},
                                  UnbiasedCase{"restir", {"candidates.source=grid", "reuse.weights=unbiased"}, true},
                                  UnbiasedCase{"restir", {"candidates.source=grid", "reuse.weights=pairwise"}, true}})
      testAgainstReference(s, u, 96, 3, 8192);
  }
}

// bvh.fallback: the poster's source with its out-of-box candidates (the defensive share, and
// all of them where R(x) is empty) from the power pmf, the grid or the light tree instead of
// uniformly.
TEST(BvhFallback, PmfMatchesFrequencies) {
  int tests = 0;
  for (const char* fallback : {"power", "grid", "tree"})
    for (const char* mode : {"defensive", "truncated"})
      for (const SceneCase& c : sourceScenes()) {
        Scene s = loadBuiltin(c.name, c.keys, 8, 8);
        EmitterSet set(s);
        RayTracer tracer(s);
        Params p;
        p.set("bvh.fallback", fallback), p.set("bvh.mode", mode), p.set("bvh.threshold", "0.05");
        const BvhSource src = makeBvhSource(set, tracer, p);
        for (const SurfacePoint& sp : pointsNear(set, 2, 41, c.spread)) {
          SCOPED_TRACE(std::string(c.name) + " " + fallback + " " + mode + " point " + std::to_string(tests));
          checkSourcePmf(src, set.size(), sp, 32, 100000, sidak(kAlpha, 36), 700 + uint64_t(tests++));
        }
      }
}

// bvh.fallback=tiles: the out-of-box candidates from x's light tile of the frame, small tiles so
// that a tile holds few of the emitters; over frames the frequencies match the pmf.
TEST(BvhFallback, TilesPmfMatchesFrequenciesOverFrames) {
  int tests = 0;
  for (const char* mode : {"defensive", "truncated"})
    for (const SceneCase& c : sourceScenes()) {
      Scene s = loadBuiltin(c.name, c.keys, 8, 8);
      EmitterSet set(s);
      RayTracer tracer(s);
      Params p;
      p.set("bvh.fallback", "tiles"), p.set("bvh.mode", mode), p.set("bvh.threshold", "0.05");
      p.set("tiles.count", "4"), p.set("tiles.size", "8");
      BvhSource src = makeBvhSource(set, tracer, p);
      ASSERT_TRUE(src.fullSupport() || std::string(mode) == "truncated");
      for (const SurfacePoint& sp : pointsNear(set, 2, 47, c.spread)) {
        SCOPED_TRACE(std::string(c.name) + " " + mode + " point " + std::to_string(tests));
        checkSourcePmfOverFrames(src, set.size(), sp, 32, 40000, sidak(kAlpha, 12), 1100 + uint64_t(tests++));
      }
    }
}

// The region cache turns itself off where it does not pay and on again where it hits: R(x) is
// the uncached one's either way. Scattered points (a new cube each, R(x) mostly empty) make the
// probe bypass it; then points packed into one cube are served from it once the bypass has run
// out.
TEST(BvhCache, BypassWhereItMissesKeepsRelevantSets) {
  Scene s = loadBuiltin("fairground", {{"emitters", "20000"}}, 8, 8);
  EmitterSet set(s);
  RayTracer tracer(s);
  Params cached, direct;
  direct.set("bvh.cache", "false");
  for (Params* p : {&cached, &direct}) p->set("bvh.threshold", "1");  // small boxes, as with many emitters
  const BvhSource a = makeBvhSource(set, tracer, cached), b = makeBvhSource(set, tracer, direct);
  BvhSource::Scratch sa, sb;
  size_t nonEmpty = 0, relevant = 0;
  auto same = [&](const SurfacePoint& sp) {
    const auto la = a.prepare(sp, sa), lb = b.prepare(sp, sb);
    ASSERT_EQ(std::vector<uint32_t>(la.relevant, la.relevant + la.count),
              std::vector<uint32_t>(lb.relevant, lb.relevant + lb.count));
    nonEmpty += la.count > 0, relevant += la.count;
  };
  // Points scattered among the emitters, whose boxes are small: each in a cube of its own.
  const std::vector<SurfacePoint> scattered = pointsNear(set, 2 * int(BvhSource::kProbePoints), 71, 0.5f);
  for (const SurfacePoint& sp : scattered) same(sp);
  ASSERT_LT(relevant, scattered.size()) << "the scattered points' R(x) hold an emitter each on average";
  EXPECT_GT(sa.bypassed, 0u) << "scattered points did not turn the cache off";
  EXPECT_EQ(sb.bypassed, 0u);
  // Points within a tiny cube around one emitter's front, past the bypass: nearly all hits.
  const uint64_t bypassEnd = BvhSource::kBypassPoints + BvhSource::kProbePoints;
  SurfacePoint p0 = scattered.front();
  const Emitter& em = set.emitters[0];
  p0.x = em.p0 + (em.e1 + em.e2) * (1.0f / 3.0f) + em.n * 0.01f;
  Sampler rng(72, 0, 0, 0);
  uint64_t missesBefore = 0, bypassedBefore = 0;
  for (uint64_t i = 0; i < 2 * bypassEnd; ++i) {
    if (i == bypassEnd) missesBefore = sa.misses, bypassedBefore = sa.bypassed;
    SurfacePoint sp = p0;
    sp.x = p0.x + Vec3(rng.next(), rng.next(), rng.next()) * 1e-4f;
    same(sp);
  }
  EXPECT_EQ(sa.bypassed, bypassedBefore) << "the cache stayed off where it hits";
  EXPECT_LE(sa.misses - missesBefore, 2u);
  EXPECT_GT(nonEmpty, 0u);
}

// The cube lists are shared by the threads and kept from frame to frame: a second scratch (another
// thread, or the next frame's) over the same points runs no region query, and R(x) is the uncached
// source's at every point; moving the emitters empties the cache.
TEST(BvhCache, SharedListsServeEveryThreadAndFrame) {
  MovingFairground m;
  EmitterSet& set = m.set;
  SceneMotion& motion = m.motion;
  Params cached, direct;
  direct.set("bvh.cache", "false");
  BvhSource a = makeBvhSource(set, m.tracer, cached), b = makeBvhSource(set, m.tracer, direct);
  // Points as a frame's pixels give them: ten in a tiny cube around each of 60 places.
  std::vector<SurfacePoint> points;
  Sampler rng(74, 0, 0, 0);
  for (const SurfacePoint& centre : pointsNear(set, 60, 73, 0.5f))
    for (int k = 0; k < 10; ++k) {
      SurfacePoint sp = centre;
      sp.x = centre.x + Vec3(rng.next(), rng.next(), rng.next()) * 1e-4f;
      points.push_back(sp);
    }
  size_t nonEmpty = 0;
  auto pass = [&](BvhSource::Scratch& sa) {
    BvhSource::Scratch sb;
    for (const SurfacePoint& sp : points) {
      const auto la = a.prepare(sp, sa), lb = b.prepare(sp, sb);
      ASSERT_EQ(std::vector<uint32_t>(la.relevant, la.relevant + la.count),
                std::vector<uint32_t>(lb.relevant, lb.relevant + lb.count));
      nonEmpty += la.count > 0;
    }
  };
  BvhSource::Scratch first, second;
  pass(first);
  EXPECT_GT(first.misses, 0u);
  EXPECT_EQ(first.bypassed, 0u) << "a cache with room turned itself off";
  pass(second);
  EXPECT_EQ(second.misses, 0u) << "the second scratch did not find the first one's lists";
  const BvhSource::Scratch* both[] = {&first, &second};
  const nlohmann::json st = a.stats(both);
  EXPECT_GT(st["region_cache_cubes"].get<size_t>(), 0u);
  EXPECT_GT(st["region_cache_mb"].get<double>(), 0.0);
  EXPECT_GT(nonEmpty, 0u);
  // The emitters move: the lists go, and R(x) follows the new boxes.
  ASSERT_TRUE(motion.pose(7));
  a.update(), b.update();
  EXPECT_EQ(a.stats({})["region_cache_cubes"].get<size_t>(), 0u);
  BvhSource::Scratch third;
  pass(third);
  EXPECT_GT(third.misses, 0u);
}

TEST(BvhFallback, DefensiveIsUnbiased) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = c.keys.empty() ? loadBuiltin(c.name, {}, 16, 16) : loadBuiltin(c.name, c.keys, 24, 14);
    for (const char* fallback : {"bvh.fallback=power", "bvh.fallback=grid"})
      for (const UnbiasedCase& u :
           {UnbiasedCase{"ris", {"candidates.source=bvh", "bvh.mode=defensive", fallback}, true},
            UnbiasedCase{"restir-bvh", {"bvh.mode=defensive", fallback, "reuse.weights=pairwise"}, true}})
        testAgainstReference(s, u, 96, 3, 8192);
    // The tiles and tree fallbacks through restir-bvh (their pmfs are tested above).
    for (const char* fallback : {"bvh.fallback=tiles", "bvh.fallback=tree"})
      testAgainstReference(
          s, UnbiasedCase{"restir-bvh", {"bvh.mode=defensive", fallback, "reuse.weights=pairwise"}, true}, 96, 3, 8192);
  }
}

// bvh.weighting=bound: inside R(x) each emitter drawn in proportion to its irradiance bound at
// x (BvhSource::boundWeight), every mode and a fallback; the frequencies match the pmf, and the
// unbiased modes stay unbiased.
TEST(BvhWeighting, BoundPmfMatchesFrequencies) {
  int tests = 0;
  for (const char* mode : {"truncated", "defensive", "adaptive"})
    for (const char* fallback : {"uniform", "power"})
      for (const SceneCase& c : sourceScenes()) {
        Scene s = loadBuiltin(c.name, c.keys, 8, 8);
        EmitterSet set(s);
        RayTracer tracer(s);
        Params p;
        p.set("bvh.weighting", "bound"), p.set("bvh.fallback", fallback), p.set("bvh.mode", mode);
        p.set("bvh.threshold", "0.05");
        const BvhSource src = makeBvhSource(set, tracer, p);
        for (const SurfacePoint& sp : pointsNear(set, 2, 43, c.spread)) {
          SCOPED_TRACE(std::string(c.name) + " " + mode + " " + fallback + " point " + std::to_string(tests));
          checkSourcePmf(src, set.size(), sp, 32, 100000, sidak(kAlpha, 36), 900 + uint64_t(tests++));
        }
      }
}

TEST(BvhWeighting, BoundIsUnbiased) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = c.keys.empty() ? loadBuiltin(c.name, {}, 16, 16) : loadBuiltin(c.name, c.keys, 24, 14);
    for (const UnbiasedCase& u :
         {UnbiasedCase{"ris", {"candidates.source=bvh", "bvh.mode=defensive", "bvh.weighting=bound"}, true},
          UnbiasedCase{"restir-bvh", {"bvh.mode=adaptive", "bvh.weighting=bound", "reuse.weights=pairwise"}, true},
          UnbiasedCase{"restir-bvh", {"bvh.mode=defensive", "bvh.weighting=bound", "reuse.weights=unbiased"}, true}})
      testAgainstReference(s, u, 96, 3, 8192);
  }
}

// candidates.stratify: each technique's run of candidates over the strata of its uniform
// numbers. The candidates of one trial depend on each other, so one of them a trial counts
// (onePerTrial): its marginal is the mixture pmf, every mode, fallback and weighting.
TEST(BvhStratify, PmfMatchesFrequencies) {
  int tests = 0;
  for (const char* mode : {"truncated", "defensive", "adaptive"})
    for (const char* fallback : {"uniform", "power", "tree"})
      for (const char* weighting : {"uniform", "bound"})
        for (const SceneCase& c : sourceScenes()) {
          if (std::string(weighting) == "bound" && std::string(fallback) != "uniform") continue;
          Scene s = loadBuiltin(c.name, c.keys, 8, 8);
          EmitterSet set(s);
          RayTracer tracer(s);
          Params p;
          p.set("bvh.mode", mode), p.set("bvh.fallback", fallback), p.set("bvh.weighting", weighting);
          p.set("bvh.threshold", "0.05"), p.set("candidates.stratify", "true");
          const BvhSource src = makeBvhSource(set, tracer, p);
          ASSERT_TRUE(src.stratified());
          for (const SurfacePoint& sp : pointsNear(set, 2, 53, c.spread)) {
            SCOPED_TRACE(std::string(c.name) + " " + mode + " " + fallback + " " + weighting + " point " +
                         std::to_string(tests));
            checkSourcePmf(src, set.size(), sp, 32, 60000, sidak(kAlpha, 72), 1300 + uint64_t(tests++), true);
          }
        }
}

// What the strata are for: where R(x) holds L emitters and its run has at least 2L candidates,
// each emitter of R(x) is drawn in every trial (uniform weighting: the strata cover the list in
// order); independent draws miss one in some trial.
TEST(BvhStratify, EveryEmitterOfRxInEveryTrial) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 8, 8);
  EmitterSet set(s);
  RayTracer tracer(s);
  int points = 0, missedUnstratified = 0;
  for (const bool stratify : {true, false}) {
    Params p;
    p.set("bvh.threshold", "0.05"), p.set("candidates.stratify", stratify ? "true" : "false");
    const BvhSource src = makeBvhSource(set, tracer, p);
    BvhSource::Scratch scratch;
    for (const SurfacePoint& sp : pointsNear(set, 400, 59, 3.0f)) {
      const BvhSource::Local l = src.prepare(sp, scratch);
      if (l.count < 4 || l.count > 16) continue;
      points += stratify ? 1 : 0;
      for (uint64_t t = 0; t < 20; ++t) {
        Sampler rng(61, 0, t, 0);
        float u[32], pmf[32];
        uint32_t e[32];
        for (float& v : u) v = rng.next();
        src.sampleBlock(l, 0, 32, u, 32, e, pmf);
        for (uint32_t i = 0; i < l.count; ++i) {
          const bool drawn = std::find(e, e + 32, l.relevant[i]) != e + 32;
          if (stratify) {
            ASSERT_TRUE(drawn) << "emitter " << l.relevant[i] << " of " << l.count << " not drawn";
          }
          missedUnstratified += drawn ? 0 : 1;
        }
      }
    }
  }
  EXPECT_GT(points, 10);
  EXPECT_GT(missedUnstratified, 0);
}

TEST(BvhStratify, UnbiasedInRisAndRestir) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = c.keys.empty() ? loadBuiltin(c.name, {}, 16, 16) : loadBuiltin(c.name, c.keys, 24, 14);
    for (const UnbiasedCase& u :
         {UnbiasedCase{"ris", {"candidates.source=bvh", "bvh.mode=adaptive", "candidates.stratify=true"}, true},
          UnbiasedCase{"ris",
                       {"candidates.source=bvh", "bvh.mode=defensive", "candidates.bsdf=4", "candidates.stratify=true"},
                       true},
          UnbiasedCase{"restir-bvh",
                       {"bvh.mode=adaptive", "candidates.bsdf=4", "candidates.bsdf_near=4", "reuse.weights=pairwise",
                        "reuse.temporal=false", "bvh.threshold=0.01", "target.channels=norm", "reuse.passes=3",
                        "candidates.stratify=true"},
                       true}})
      testAgainstReference(s, u, 96, 3, 8192);
  }
}

// candidates.bsdf: N cosine-distributed rays per pixel, the emitter each hits first a candidate,
// light and BSDF candidates weighted by the balance heuristic over both densities. (Weighing the
// BSDF candidates as if p_B were 0 fails this test.) Unbiased in RIS, and in ReSTIR with the
// visibility-aware weights of a reused reservoir (`candidates.bsdf_reuse=shared`, the default:
// restir.h sharedWeights), truncated boxes included (the reuse weights test the BSDF support by
// a ray), or where the BSDF candidates stay the pixel's own (`own`, a full-support source).
// `own` on truncated boxes reuses a reservoir whose BSDF candidates' density leaves visibility
// out, which biases the image a little (docs/results.md), below what these small scenes
// resolve: those are measured, not claimed.
TEST(BsdfCandidates, UnbiasedInRisAndRestir) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = c.keys.empty() ? loadBuiltin(c.name, {}, 16, 16) : loadBuiltin(c.name, c.keys, 24, 14);
    for (const UnbiasedCase& u :
         {UnbiasedCase{"ris", {"candidates.bsdf=4"}, true},
          UnbiasedCase{"ris", {"candidates.bsdf=2", "candidates.source=bvh", "bvh.mode=defensive"}, true},
          UnbiasedCase{"restir", {"candidates.bsdf=4", "reuse.weights=pairwise", "reuse.temporal=false"}, true},
          UnbiasedCase{"restir", {"candidates.bsdf=4", "reuse.weights=pairwise"}, true},
          UnbiasedCase{"restir-bvh", {"candidates.bsdf=4", "bvh.mode=defensive", "reuse.weights=unbiased"}, true},
          // The study's best unbiased configuration: adaptive boxes, spatial reuse only, pairwise
          // in lanes (defensive boxes that way: BsdfCandidates.ReusedWithoutBias).
          UnbiasedCase{"restir-bvh",
                       {"candidates.bsdf=4", "bvh.mode=adaptive", "reuse.weights=pairwise", "reuse.temporal=false"},
                       true},
          // The same with BSDF candidates only near an emitter (a small kappa, so that many pixels
          // draw none: BsdfCandidates.NearEmitterSplitsThePoints), in RIS and with temporal reuse.
          UnbiasedCase{"ris",
                       {"candidates.bsdf=4", "candidates.bsdf_near=2", "candidates.source=bvh", "bvh.mode=adaptive"},
                       true},
          // Few light candidates and many BSDF ones, so that N p_B is large beside M p_L: a pixel
          // without BSDF candidates that kept N in its weights would be too dark.
          UnbiasedCase{"ris",
                       {"candidates.count=2", "candidates.bsdf=16", "candidates.bsdf_near=2", "candidates.source=bvh",
                        "bvh.mode=adaptive"},
                       true},
          UnbiasedCase{"restir-bvh",
                       {"candidates.bsdf=4", "candidates.bsdf_near=2", "bvh.mode=adaptive", "reuse.weights=pairwise",
                        "reuse.temporal=false"},
                       true},
          UnbiasedCase{"restir-bvh",
                       {"candidates.bsdf=4", "candidates.bsdf_near=2", "bvh.mode=adaptive", "reuse.weights=pairwise"},
                       true},
          // The poster's truncated boxes with BSDF candidates: every emitter a point sees unoccluded
          // can be drawn, so RIS is unbiased; the reuse weights test the BSDF support by a ray.
          UnbiasedCase{"ris", {"candidates.bsdf=4", "candidates.source=bvh"}, true},
          // BSDF rays against the emitters alone (candidates.bsdf_rays=emitters): the first emitter
          // along the ray, also behind an occluder (most rays on small city); p_B unchanged.
          UnbiasedCase{"ris", {"candidates.bsdf=4", "candidates.source=bvh", "candidates.bsdf_rays=emitters"}, true},
          UnbiasedCase{"restir-bvh",
                       {"candidates.bsdf=4", "candidates.bsdf_near=2", "bvh.mode=adaptive", "reuse.weights=pairwise",
                        "reuse.temporal=false", "candidates.bsdf_rays=emitters"},
                       true},
          UnbiasedCase{"restir-bvh", {"candidates.bsdf=4", "reuse.weights=pairwise"}, true},
          UnbiasedCase{"restir-bvh", {"candidates.bsdf=4", "reuse.weights=unbiased", "reuse.temporal=false"}, true},
          // The best unbiased configuration with its BSDF candidates the pixel's own, and with one
          // BSDF candidate where no emitter is near (candidates.bsdf_far) and a higher cutoff.
          UnbiasedCase{"restir-bvh",
                       {"candidates.bsdf=4", "candidates.bsdf_near=2", "bvh.mode=adaptive", "reuse.weights=pairwise",
                        "reuse.temporal=false", "candidates.bsdf_reuse=own"},
                       true},
          UnbiasedCase{"restir-bvh",
                       {"candidates.bsdf=4", "candidates.bsdf_near=2", "candidates.bsdf_far=1", "bvh.mode=adaptive",
                        "reuse.weights=pairwise", "candidates.bsdf_cutoff=0.5"},
                       true},
          UnbiasedCase{
              "restir-bvh", {"candidates.bsdf=4", "reuse.weights=pairwise", "candidates.bsdf_reuse=own"}, false},
          UnbiasedCase{
              "restir-bvh", {"candidates.bsdf=4", "reuse.weights=unbiased", "candidates.bsdf_reuse=own"}, false}})
      testAgainstReference(s, u, 96, 3, 8192);
  }
}

// candidates.bsdf_near: the near test of the BVH source is true exactly where some emitter of
// R(x) lies within kappa times its bounding radius of x (checked against the definition over
// the emitters whose boxes hold x), and on these scenes it splits the points, so that the
// unbiasedness cases above see pixels with and without BSDF candidates. A source without full
// support cannot drop its BSDF candidates: an InputError.
TEST(BsdfCandidates, NearEmitterSplitsThePoints) {
  for (const SceneCase& c : sourceScenes()) {
    Scene s = loadBuiltin(c.name, c.keys, 8, 8);
    EmitterSet set(s);
    RayTracer tracer(s);
    Params p;
    p.set("bvh.mode", "adaptive");
    BvhSource src = makeBvhSource(set, tracer, p);
    BvhSource::Scratch scratch;
    // Twice: as built, and after the emitters moved (update() makes the spheres anew).
    for (int moved = 0; moved < 2; ++moved) {
      if (moved) {
        for (Emitter& e : set.emitters) e.p0 = e.p0 + Vec3(0.37f, -0.21f, 0.15f) * c.spread;
        src.update();
        scratch = BvhSource::Scratch();
      }
      // Points around the emitters, most farther than 2 radii, and one in front of each of 30
      // emitters at half its radius (inside its box), so that both answers occur on every build.
      std::vector<SurfacePoint> points = pointsNear(set, 300, 53, c.spread);
      for (uint32_t e = 0; e < std::min<uint32_t>(30, uint32_t(set.size())); ++e) {
        const Emitter& em = set.emitters[e * uint32_t(set.size()) / 30];
        const Vec3 ctr = em.p0 + (em.e1 + em.e2) * (1.0f / 3.0f);
        SurfacePoint sp = points.front();
        sp.x = ctr + em.n * (0.5f * length(ctr - em.p0));
        points.push_back(sp);
      }
      int near = 0, far = 0;
      for (const SurfacePoint& sp : points) {
        const BvhSource::Local l = src.prepare(sp, scratch);
        // The definition: the least distance from x to the centroid of an emitter of R(x), in
        // units of that emitter's bounding radius.
        float least = INFINITY;
        for (uint32_t i = 0; i < l.count; ++i) {
          const Emitter& em = set.emitters[l.relevant[i]];
          const Vec3 ctr = em.p0 + (em.e1 + em.e2) * (1.0f / 3.0f);
          const float r = std::max({length(ctr - em.p0), length(ctr - em.p0 - em.e1), length(ctr - em.p0 - em.e2)});
          least = std::min(least, length(sp.x - ctr) / r);
        }
        const bool got = src.nearEmitter(l, sp, 2.0f);
        if (least < 2.0f * (1 - 1e-4f)) {
          EXPECT_TRUE(got) << c.name << " moved " << moved;
        }
        if (least > 2.0f * (1 + 1e-4f)) {
          EXPECT_FALSE(got) << c.name << " moved " << moved;
        }
        (got ? near : far)++;
      }
      EXPECT_GT(near, 0) << c.name;
      EXPECT_GT(far, 0) << c.name;
    }
  }
  Scene s = loadBuiltin("cornell", {}, 8, 8);
  const std::vector<std::string> truncated = {"candidates.bsdf=4", "candidates.bsdf_near=4"};
  EXPECT_THROW(renderWith(s, "restir-bvh", 1, 1, 1, truncated), InputError);
  // candidates.bsdf_far needs bsdf_near, and at most candidates.bsdf of them.
  const std::vector<std::string> farAlone = {"bvh.mode=adaptive", "candidates.bsdf=4", "candidates.bsdf_far=1"};
  EXPECT_THROW(renderWith(s, "restir-bvh", 1, 1, 1, farAlone), InputError);
  const std::vector<std::string> farMore = {"bvh.mode=adaptive", "candidates.bsdf=2", "candidates.bsdf_near=4",
                                            "candidates.bsdf_far=3"};
  EXPECT_THROW(renderWith(s, "restir-bvh", 1, 1, 1, farMore), InputError);
}

// Under reuse, a reservoir with BSDF candidates must not be weighted with the BSDF density
// unshadowed: that is exact where the pixel shades but leaves its reservoir short of the emitters
// it cannot see and a neighbour (or the next frame) can. Reusing such a reservoir darkened the
// full `mess` here: spatially by 0.5% (image t -4.0 against a threshold of 3.4), and with
// temporal reuse too by 0.8% (t -6.2). Both ways out are tested: the visibility-aware weights of
// a shared reservoir (`candidates.bsdf_reuse=shared`; without their visibility rays, t -3.1
// spatially and -4.0 with temporal reuse, which fails), and the BSDF candidates the pixel's own
// (`own`). Spatial reuse only, and temporal reuse too, both in lanes
// (Restir.LanesGiveTheSameImage compares the lanes with the per-pixel path, the temporal case
// included). The image mean is tested here, not each pixel: at this size a few pixels see an
// emitter's surface where ReSTIR finds reflected light of 2e-6 of the emission that the
// reference's 4096 samples never find (its variance there is 0), which the per-pixel test cannot
// weigh (docs/testing.md).
TEST(BsdfCandidates, ReusedWithoutBias) {
  Scene s = loadBuiltin("mess", {}, 80, 45);
  const int runs = scaledRuns(96);
  for (const char* reuse : {"candidates.bsdf_reuse=shared", "candidates.bsdf_reuse=own"})
    for (const char* temporal : {"reuse.temporal=false", "reuse.temporal=true"}) {
      double t = 0;
      testAgainstReference(
          s,
          {"restir-bvh", {"candidates.bsdf=4", "bvh.mode=defensive", "reuse.weights=pairwise", reuse, temporal}, false},
          runs, 3, 4096, 0, 30, &t);
      if (statisticsTested()) {
        EXPECT_LT(std::fabs(t), tThreshold(kAlpha, 1, runs - 1)) << reuse << " " << temporal;
      }
    }
}

TEST(TileSource, CandidatesAreMarginallyDistributedByThePmf) {
  // Each frame redraws the tiles; a candidate's marginal over frames is p (tile_source.h), so
  // the first candidate of a point over 40000 frames has p's frequencies. Within a frame every
  // candidate is an entry of the point's tile, with p's pmf, and the point keeps its tile.
  Scene s = loadBuiltin("mess", {{"emitters", "12"}}, 8, 8);
  EmitterSet set(s);
  ASSERT_GE(set.size(), 12u);
  for (const char* from : {"power", "uniform"}) {
    SCOPED_TRACE(from);
    Params p;
    p.set("tiles.from", from);
    p.set("tiles.count", "3");
    p.set("tiles.size", "5");
    TileSource tiles = makeTileSource(set, RayTracer(s), p);
    ASSERT_TRUE(tiles.fullSupport());
    const SurfacePoint sp = pointsNear(set, 1, 5, 1.0f).front();
    TileSource::Scratch scratch;
    std::vector<double> prob(set.size()), obs(set.size(), 0.0);
    double total = 0;
    for (uint32_t e = 0; e < set.size(); ++e) total += prob[e] = tiles.pmf({}, e, 32);
    ASSERT_NEAR(total, 1.0, 1e-4);
    const int frames = 40000;
    for (int f = 0; f < frames; ++f) {
      tiles.beginFrame(FrameKey(9, uint32_t(f)));
      const TileSource::Local l = tiles.prepare(sp, scratch);
      ASSERT_EQ(tiles.prepare(sp, scratch).tile, l.tile);
      Sampler rng(10, uint32_t(f), 0, 0);
      float u[32], pmf[32];
      uint32_t e[32];
      for (float& v : u) v = rng.next();
      tiles.sampleBlock(l, 0, 32, u, 32, e, pmf);
      std::vector<uint32_t> tile;
      for (int k = 0; k < 5; ++k) {
        float q[1] = {(float(k) + 0.5f) / 5.0f}, pk;
        uint32_t ek;
        tiles.sampleBlock(l, 0, 32, q, 1, &ek, &pk);
        tile.push_back(ek);
      }
      for (int j = 0; j < 32; ++j) {
        ASSERT_NE(std::find(tile.begin(), tile.end(), e[j]), tile.end()) << "a candidate outside its tile";
        ASSERT_FLOAT_EQ(pmf[j], float(prob[e[j]]));
      }
      obs[e[0]] += 1;
    }
    EXPECT_GT(chiSquarePValue(obs, prob, frames), kAlpha) << "frequencies do not match the pmf";
  }
}
