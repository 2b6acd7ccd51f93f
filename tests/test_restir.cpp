// Reservoirs, candidate pmfs, the light BVH's point query, and the unbiasedness of every
// configuration claimed unbiased (per-pixel t-tests of many independent runs against the
// reference); the biased ones have their bias measured and printed.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "core/transpose.h"
#include "estimators/resampling.h"
#include "estimators/restir.h"
#include "lights/bvh_source.h"
#include "render/parallel.h"
#include "render_helpers.h"
#include "scene/mesh_builder.h"
#include "schedules.h"
#include "simd_targets.h"
#include "stats.h"
#include "unbiased_harness.h"

using namespace restir;
using namespace restir::test;

namespace {
/// Emitters scattered in a 10 m cube, facing random axis directions.
Scene scatteredEmitters(int n, uint64_t seed) {
  Scene s;
  uint32_t m = addMaterial(s, "light", Vec3(0.5f), Vec3(3.0f, 2.0f, 1.0f));
  uint32_t m2 = addMaterial(s, "light2", Vec3(0.5f), Vec3(30.0f, 30.0f, 30.0f), true);
  for (int i = 0; i < n; ++i) {
    Sampler r(seed, 0, uint64_t(i), 0);
    Vec3 c(10 * r.next(), 10 * r.next(), 10 * r.next());
    float a = 0.05f + 0.3f * r.next();
    int axis = int(r.nextIndex(3));
    Vec3 u(0.0f), v(0.0f);
    u[(axis + 1) % 3] = a;
    v[(axis + 2) % 3] = a;
    if (r.next() < 0.5f) std::swap(u, v);
    addTriangle(s, c, c + u, c + v, i % 5 == 0 ? m2 : m);
  }
  s.source = "scattered";
  return s;
}

/// scatteredEmitters(n, seed) with its tracer, emitter set and influence options (threshold
/// 0.05), for the light-BVH tests.
struct BvhScene {
  Scene s;
  RayTracer tracer;
  EmitterSet set;
  InfluenceOptions io;
  BvhScene(int n, uint64_t seed) : s(scatteredEmitters(n, seed)), tracer(s), set(s) { io.threshold = 0.05; }
};
}  // namespace

TEST(Reservoir, SelectionProportionalToWeight) {
  std::vector<float> w = {0.5f, 2.0f, 0.0f, 1.0f, 4.0f, 0.25f, 3.0f, 1.5f};
  double sum = 0;
  for (float x : w) sum += x;
  std::vector<double> obs(w.size(), 0), prob(w.size());
  for (size_t i = 0; i < w.size(); ++i) prob[i] = w[i] / sum;
  const int n = 200000;
  for (int t = 0; t < n; ++t) {
    Sampler rng(21, 0, uint64_t(t), 0);
    StreamingReservoir r;
    for (size_t i = 0; i < w.size(); ++i) r.update({uint32_t(i), {}}, w[i], 1.0f, rng.next());
    ASSERT_TRUE(r.y.valid());
    obs[r.y.emitter] += 1;
    ASSERT_FLOAT_EQ(r.wSum, float(sum));
  }
  EXPECT_GT(chiSquarePValue(obs, prob, n), sidak(kAlpha, 2));
}

TEST(Reservoir, MergeEqualsOneStream) {
  // Two streams, each in its own reservoir, merged by resampling with weight wSum: the result
  // must select each item with probability w_i / sum over both streams.
  std::vector<float> a = {1.0f, 3.0f, 0.5f}, b = {2.0f, 0.25f, 4.0f, 1.0f};
  double sum = 0;
  for (float x : a) sum += x;
  for (float x : b) sum += x;
  std::vector<double> obs(a.size() + b.size(), 0), prob;
  for (float x : a) prob.push_back(x / sum);
  for (float x : b) prob.push_back(x / sum);
  const int n = 200000;
  for (int t = 0; t < n; ++t) {
    Sampler rng(22, 0, uint64_t(t), 0);
    StreamingReservoir ra, rb;
    for (size_t i = 0; i < a.size(); ++i) ra.update({uint32_t(i), {}}, a[i], 1.0f, rng.next());
    for (size_t i = 0; i < b.size(); ++i) rb.update({uint32_t(a.size() + i), {}}, b[i], 1.0f, rng.next());
    StreamingReservoir merged = ra;
    merged.update(rb.y, rb.wSum, 1.0f, rng.next());
    ASSERT_NEAR(merged.wSum, sum, 1e-5);
    obs[merged.y.emitter] += 1;
  }
  EXPECT_GT(chiSquarePValue(obs, prob, n), sidak(kAlpha, 2));
}

TEST(Reservoir, BlockUpdateEqualsStream) {
  // updateBlock must reproduce update() exactly: the same sums, the same kept sample, with
  // zero, negative and NaN weights skipped.
  for (int t = 0; t < 2000; ++t) {
    Sampler rng(23, 0, uint64_t(t), 0);
    const int n = 1 + int(rng.nextIndex(kTargetBatch));
    LightSample x[kTargetBatch];
    float w[kTargetBatch], pHat[kTargetBatch], u[kTargetBatch];
    for (int j = 0; j < n; ++j) {
      x[j] = {uint32_t(j), {rng.next(), rng.next()}};
      float k = rng.next();
      w[j] = k < 0.1f ? 0.0f : (k < 0.15f ? -1.0f : (k < 0.18f ? std::nanf("") : 10 * rng.next()));
      pHat[j] = rng.next();
      u[j] = rng.next();
    }
    StreamingReservoir a, b;
    if (t % 2) a.update({999, {}}, 3.0f, 0.5f, 0.0f), b = a;  // a non-empty start
    for (int j = 0; j < n; ++j) a.update(x[j], w[j], pHat[j], u[j]);
    b.updateBlock(x, w, pHat, u, n);
    ASSERT_EQ(a.y.emitter, b.y.emitter) << t;
    ASSERT_EQ(a.y.b.x, b.y.b.x);
    ASSERT_EQ(a.wSum, b.wSum);
    ASSERT_EQ(a.pHatY, b.pHatY);
  }
}

TEST(Reservoir, LanesEqualStreams) {
  forEachSimdTarget([&](const std::string&) {
    // StreamingLanes must give every lane the wSum and the choice of a StreamingReservoir fed
    // the lane's candidates one by one, with zero, negative and NaN weights skipped.
    for (int t = 0; t < 300; ++t) {
      Sampler rng(29, 0, uint64_t(t), 0);
      const int n = 1 + int(rng.nextIndex(100));
      std::vector<float> w(size_t(n) * kLanes), u(w.size());
      for (size_t i = 0; i < w.size(); ++i) {
        float k = rng.next();
        w[i] = k < 0.1f ? 0.0f : (k < 0.15f ? -1.0f : (k < 0.18f ? std::nanf("") : 10 * rng.next()));
        u[i] = rng.next();
      }
      StreamingLanes lanes;
      lanes.stream(w.data(), u.data(), n);
      for (int l = 0; l < kLanes; ++l) {
        StreamingReservoir s;
        int kept = -1;
        for (int j = 0; j < n; ++j)
          if (s.update({uint32_t(j), {}}, w[size_t(j) * kLanes + l], 1.0f, u[size_t(j) * kLanes + l])) kept = j;
        ASSERT_EQ(lanes.kept[l], kept) << t << " lane " << l;
        ASSERT_EQ(lanes.wSum[l], s.wSum) << t << " lane " << l;
      }
    }
  });
}

TEST(Reservoir, TransposeRows16MovesEveryValue) {
  forEachSimdTarget([&](const std::string&) {
    // transposeRows16 (4 x 4 register transposes, then a scalar tail) must put row l, column i
    // at out[i * 16 + l] for every row length, whole blocks of 16 and tails alike, and any stride.
    for (int t = 0; t < 200; ++t) {
      Sampler rng(31, 0, uint64_t(t), 0);
      const int n = 1 + int(rng.nextIndex(100));
      const size_t stride = size_t(n) + rng.nextIndex(8);
      std::vector<float> in(stride * 16), out(size_t(n) * 16, -1.0f);
      for (float& v : in) v = rng.next();
      transposeRows16(in.data(), stride, n, out.data());
      for (int l = 0; l < 16; ++l)
        for (int i = 0; i < n; ++i)
          ASSERT_EQ(out[size_t(i) * 16 + l], in[size_t(l) * stride + i])
              << "n " << n << " row " << l << " column " << i;
    }
  });
}

TEST(Target, BatchEqualsScalarBitForBit) {
  for (TargetChannels target : {TargetChannels::Luminance, TargetChannels::Norm})
    forEachSimdTarget([&](const std::string&) {
      // Random shading points (some invalid, some on the emitters' planes) against every kind of
      // emitter: targetPdfBatch must return targetPdf's values exactly, and the areas; for both
      // scores of the contribution (target.channels).
      Scene scene = scatteredEmitters(300, 24);
      EmitterSet set(scene);
      set.target = target;
      int nonzero = 0;
      for (int t = 0; t < 3000; ++t) {
        Sampler rng(24, 1, uint64_t(t), 0);
        SurfacePoint sp;
        sp.valid = t % 17 != 0;
        sp.x = Vec3(12 * rng.next() - 1, 12 * rng.next() - 1, 12 * rng.next() - 1);
        sp.n = normalize(Vec3(rng.next() - 0.5f, rng.next() - 0.5f, rng.next() - 0.5f));
        sp.albedo = Vec3(rng.next(), rng.next(), rng.next());
        const int n = 1 + int(rng.nextIndex(kTargetBatch));
        LightSample y[kTargetBatch];
        for (int j = 0; j < n; ++j)
          y[j] = {rng.nextIndex(uint32_t(set.size())), sampleTriangleUniform(rng.next(), rng.next())};
        if (t % 29 == 0) sp.x = set.emitters[y[0].emitter].point(y[0].b);  // distance zero
        float pHat[kTargetBatch], area[kTargetBatch];
        targetPdfBatch(sp, set, y, n, pHat, area);
        for (int j = 0; j < n; ++j) {
          float ref = targetPdf(sp, set, y[j]);
          ASSERT_EQ(std::memcmp(&ref, &pHat[j], sizeof(float)), 0) << t << " " << j << ": " << ref << " vs " << pHat[j];
          ASSERT_EQ(area[j], set.emitters[y[j].emitter].area());
          nonzero += ref > 0;
        }
      }
      EXPECT_GT(nonzero, 10000);  // the comparison covered lit samples, not only zeros
    });
}

TEST(Reuse, LanesEqualCombineReservoirs) {
  forEachSimdTarget([&](const std::string&) {
    // Random combinations (invalid samples, zero and NaN W, zero M, slots not taken, lanes
    // partly filled, receivers on an emitter) run 16 at a time in SIMD lanes with every weight
    // that has a lanes form, the unbiased ones from domains of their own: every result must
    // equal combineReservoirs' bit for bit, and for the biased weight the count of target
    // evaluations too.
    Scene scene = scatteredEmitters(300, 25);
    EmitterSet set(scene);
    RayTracer tracer(scene);
    const FullSupport full;
    auto lanes = std::make_unique<CombineLanes>();
    for (const ReuseWeight& weight : reuseWeights()) {
      if (!weight.lanes) continue;
      SCOPED_TRACE(weight.name);
      CombineOptions options;
      options.weights = &weight;
      lanes->domains = weight.needsDomains;
      int kept = 0;
      for (int t = 0; t < 300; ++t) {
        Sampler rng(25, 0, uint64_t(t), 0);
        lanes->lanes = 1 + int(rng.nextIndex(kLanes));
        lanes->slots = 1 + int(rng.nextIndex(t % 3 == 0 ? CombineLanes::kSlots : 10));
        SurfacePoint q[kLanes];
        std::vector<SurfacePoint> domain(size_t(kLanes) * CombineLanes::kSlots);
        std::vector<Reservoir> r(domain.size());
        std::vector<bool> use(r.size());
        auto randomPoint = [&](SurfacePoint& p) {
          p.valid = true;
          p.x = Vec3(12 * rng.next() - 1, 12 * rng.next() - 1, 12 * rng.next() - 1);
          p.n = normalize(Vec3(rng.next() - 0.5f, rng.next() - 0.5f, rng.next() - 0.5f));
          p.albedo = Vec3(rng.next(), rng.next(), rng.next());
        };
        for (int l = 0; l < lanes->lanes; ++l) {
          randomPoint(q[l]);
          Sampler stream(26, uint32_t(t), uint64_t(l), 0, rng.nextIndex(50));
          if (t % 23 == 0) {  // a receiver on an emitter
            const uint32_t e = rng.nextIndex(uint32_t(set.size()));
            q[l].x = set.emitters[e].point({0.3f, 0.3f});
          }
          lanes->setReceiver(l, q[l], stream);
          for (int i = 0; i < lanes->slots; ++i) {
            const size_t at = size_t(l) * CombineLanes::kSlots + i;
            Reservoir& x = r[at];
            if (rng.next() > 0.1f)
              x.y = {rng.nextIndex(uint32_t(set.size())), sampleTriangleUniform(rng.next(), rng.next())};
            const float kind = rng.next();
            x.W = kind < 0.1f ? 0.0f : (kind < 0.12f ? std::nanf("") : 5 * rng.next());
            x.M = rng.next() < 0.05f ? 0.0f : float(1 + rng.nextIndex(40));
            use[at] = i == 0 || rng.next() < 0.7f;
            // The biased weight's domains are the receiver (they are not read); slot 0's always.
            domain[at] = q[l];
            if (weight.needsDomains && i > 0) randomPoint(domain[at]);
            // A reservoir carries its sample's target at its domain (Reservoir::pHat).
            x.pHat = targetPdf(domain[at], set, x.y);
            lanes->setInput(i, l, x, use[at], domain[at]);
          }
        }
        Reservoir out[kLanes];
        const uint64_t evals0 = localCounters().targetEvals;
        combineLanes(*lanes, set, weight, out);
        const uint64_t evals1 = localCounters().targetEvals;
        for (int l = 0; l < lanes->lanes; ++l) {
          ReuseInput inputs[CombineLanes::kSlots];
          int n = 0;
          for (int i = 0; i < lanes->slots; ++i) {
            const size_t at = size_t(l) * CombineLanes::kSlots + i;
            if (use[at]) inputs[n++] = {&r[at], &domain[at]};
          }
          Sampler stream(26, uint32_t(t), uint64_t(l), 0, lanes->dim[l]);
          Reservoir ref = combineReservoirs(q[l], inputs, n, set, tracer, full, options, stream);
          ASSERT_EQ(ref.y.emitter, out[l].y.emitter) << t << " " << l;
          ASSERT_EQ(std::memcmp(&ref.y.b, &out[l].y.b, sizeof(Vec2)), 0) << t << " " << l;
          ASSERT_EQ(std::memcmp(&ref.W, &out[l].W, sizeof(float)), 0)
              << t << " " << l << ": " << ref.W << " vs " << out[l].W;
          ASSERT_EQ(ref.M, out[l].M) << t << " " << l;
          ASSERT_EQ(std::memcmp(&ref.pHat, &out[l].pHat, sizeof(float)), 0) << t << " " << l;
          kept += ref.y.valid();
        }
        if (!weight.needsDomains) {
          ASSERT_EQ(localCounters().targetEvals - evals1, evals1 - evals0) << t;
        }
        // The result carries its sample's target at the receiver, the one it was made for.
        for (int l = 0; l < lanes->lanes; ++l) {
          const float pHat = out[l].y.valid() ? targetPdf(q[l], set, out[l].y) : 0.0f;
          ASSERT_EQ(std::memcmp(&out[l].pHat, &pHat, sizeof(float)), 0) << t << " " << l;
        }
      }
      EXPECT_GT(kept, 1000);  // about half the combinations or more kept a sample
    }
  });
}

namespace {
/// 3000 boxes in a 100 m cube, half-sizes 0.1 to 0.1 + maxHalf; every 50th a point box.
std::vector<Box> randomBoxes(uint64_t seed, uint32_t stream, float maxHalf) {
  std::vector<Box> boxes;
  for (int i = 0; i < 3000; ++i) {
    Sampler r(seed, stream, uint64_t(i), 0);
    Vec3 c(100 * r.next(), 100 * r.next(), 100 * r.next());
    Vec3 h(0.1f + maxHalf * r.next(), 0.1f + maxHalf * r.next(), 0.1f + maxHalf * r.next());
    if (i % 50 == 0) h = Vec3(0.0f);  // degenerate (point) boxes
    boxes.push_back({c - h, c + h});
  }
  return boxes;
}

/// q's answer at p, sorted, and the boxes that contain p (by brute force).
std::pair<std::vector<uint32_t>, std::vector<uint32_t>> queryAndBruteForce(const BoxQuery& q,
                                                                           const std::vector<Box>& boxes, Vec3 p) {
  std::vector<uint32_t> got, expected;
  q.query(p, got);
  std::sort(got.begin(), got.end());
  for (uint32_t i = 0; i < boxes.size(); ++i)
    if (boxes[i].contains(p)) expected.push_back(i);
  return {got, expected};
}
}  // namespace

TEST(LightBvh, PointQueryMatchesBruteForce) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    std::vector<Box> boxes = randomBoxes(seed, 1, 20.0f);
    BoxQuery q(boxes);
    for (int k = 0; k < 2000; ++k) {
      Sampler r(seed, 2, uint64_t(k), 0);
      Vec3 p(100 * r.next(), 100 * r.next(), 100 * r.next());
      if (k % 10 == 0) p = boxes[size_t(k) % boxes.size()].hi;  // exactly on a corner
      const auto [got, expected] = queryAndBruteForce(q, boxes, p);
      ASSERT_EQ(got, expected) << "seed " << seed << " point " << k;
    }
  }
}

// Small boxes far apart leave most of the space empty: the occupancy grid answers most queries
// without Embree, and must never drop a box, on a box's faces and corners, at the bounds'
// extreme corner, just outside a box, nor after a refit moves the boxes.
TEST(LightBvh, OccupancyGridKeepsEveryBox) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    std::vector<Box> boxes = randomBoxes(seed, 5, 0.05f);
    for (bool refit : {false, true}) {
      BoxQuery q(boxes, refit);
      if (refit) {  // the same boxes, each moved by up to 2 m
        for (size_t i = 0; i < boxes.size(); ++i) {
          Sampler r(seed, 7, uint64_t(i), 0);
          const Vec3 d(2 * r.next(), 2 * r.next(), -2 * r.next());
          boxes[i] = {boxes[i].lo + d, boxes[i].hi + d};
        }
        q.refit(boxes);
      }
      ASSERT_GT(q.occupancyCells(), 0u) << "the grid is off: this test would not test it";
      Box all;
      for (const Box& b : boxes) all.extend(b);
      int inside = 0;
      for (int k = 0; k < 6000; ++k) {
        Sampler r(seed, 6, uint64_t(k), 0);
        const Box& b = boxes[size_t(r.nextIndex(uint32_t(boxes.size())))];
        Vec3 p(100 * r.next(), 100 * r.next(), 100 * r.next());
        switch (k % 6) {
          case 1:
            p = b.lo;
            break;
          case 2:
            p = b.hi;
            break;
          case 3:
            p = Vec3(b.lo.x, b.hi.y, b.center().z);
            break;
          case 4:  // just outside
            p = Vec3(std::nextafter(b.hi.x, kInf), b.hi.y, b.hi.z);
            break;
          case 5:
            p = k % 12 == 5 ? all.hi : all.lo;
            break;
          default:
            break;
        }
        const auto [got, expected] = queryAndBruteForce(q, boxes, p);
        inside += !expected.empty();
        ASSERT_EQ(got, expected) << "seed " << seed << " refit " << refit << " point " << k;
      }
      EXPECT_GT(inside, 2000);  // the corner and face points
    }
  }
}

TEST(LightBvh, RegionQueryMatchesBruteForce) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    std::vector<Box> boxes = randomBoxes(seed, 3, 10.0f);
    BoxQuery q(boxes);
    std::vector<uint32_t> got;
    for (int k = 0; k < 1000; ++k) {
      Sampler r(seed, 4, uint64_t(k), 0);
      Vec3 c(100 * r.next(), 100 * r.next(), 100 * r.next());
      float side = k % 3 == 0 ? 0.0f : 5.0f * r.next() * r.next();
      Box region{c - Vec3(side * 0.5f), c + Vec3(side * 0.5f)};
      if (k % 7 == 0) {  // a region whose corner touches a box's corner exactly
        const Box& b = boxes[size_t(k) % boxes.size()];
        region = {b.hi, b.hi + Vec3(side)};
      }
      got.clear();
      q.queryRegion(region, got);
      std::sort(got.begin(), got.end());
      std::vector<uint32_t> expected;
      for (uint32_t i = 0; i < boxes.size(); ++i)
        if (boxes[i].overlaps(region)) expected.push_back(i);
      ASSERT_EQ(got, expected) << "seed " << seed << " region " << k;
    }
  }
}

// The per-thread region cache of BvhSource::prepare returns exactly the uncached R(x), in the
// same order, along a path of nearby points (cache hits) with jumps (misses) and returns to
// the path's start (hits on cubes cached before the jump, or misses where another cube took
// their slot).
TEST(LightBvh, CachedRelevantSetsEqualUncached) {
  BvhScene scene(2000, 5);
  BvhSource cached(scene.set, scene.tracer, scene.io, BvhSource::Mode::Truncated, 0.125, true);
  BvhSource plain(scene.set, scene.tracer, scene.io, BvhSource::Mode::Truncated, 0.125, false);
  BvhSource::Scratch a, b;
  SurfacePoint sp;
  sp.valid = true;
  sp.n = Vec3(0, 1, 0);
  sp.x = Vec3(5.0f);
  size_t hits = 0, nonEmpty = 0;
  Vec3 start = sp.x, walk = sp.x;
  for (int k = 0; k < 20000; ++k) {
    Sampler r(77, 0, uint64_t(k), 0);
    if (k % 200 == 0)
      start = walk = Vec3(10 * r.next(), 10 * r.next(), 10 * r.next());
    else
      walk = walk + Vec3(r.next() - 0.5f, r.next() - 0.5f, r.next() - 0.5f) * 0.02f;
    sp.x = k % 10 == 5 ? start : walk;
    const uint64_t before = a.misses;
    auto la = cached.prepare(sp, a);
    auto lb = plain.prepare(sp, b);
    hits += a.misses == before ? 1 : 0;
    nonEmpty += la.count > 0 ? 1 : 0;
    ASSERT_EQ(std::vector<uint32_t>(la.relevant, la.relevant + la.count),
              std::vector<uint32_t>(lb.relevant, lb.relevant + lb.count))
        << "point " << k;
  }
  EXPECT_GT(hits, 10000u) << "the path should mostly stay inside cached cubes";
  EXPECT_GT(nonEmpty, 10000u) << "most points should have relevant emitters";
}

namespace {
void checkBvhPmf(BvhSource::Mode mode) {
  BvhScene b(400, 9);
  const EmitterSet& set = b.set;
  BvhSource src(set, b.tracer, b.io, mode, 0.125);
  const uint32_t M = 16;
  const int points = 4;
  for (int k = 0; k < points; ++k) {
    SurfacePoint sp;
    sp.valid = true;
    sp.x = Vec3(2.0f + 2.0f * k, 5.0f, 5.0f);
    sp.n = Vec3(0, 1, 0);
    BvhSource::Scratch scratch;
    auto local = src.prepare(sp, scratch);
    std::vector<double> prob(set.size(), 0), obs(set.size(), 0);
    double total = 0;
    for (uint32_t e = 0; e < set.size(); ++e) {
      prob[e] = src.pmf(local, e, M);
      total += prob[e];
    }
    ASSERT_NEAR(total, 1.0, 1e-4);
    const int n = 40000 * int(M);
    for (int t = 0; t < n; ++t) {
      Sampler rng(31, uint32_t(k), uint64_t(t), 0);
      float pmf;
      uint32_t e = src.sample(local, uint32_t(t) % M, M, rng.next(), pmf);
      ASSERT_FLOAT_EQ(pmf, float(prob[e]));
      obs[e] += 1;
    }
    EXPECT_GT(chiSquarePValue(obs, prob, n), sidak(kAlpha, points * 2)) << "point " << k << " |R| " << local.count;
    if (mode != BvhSource::Mode::Truncated) {
      for (double p : prob) EXPECT_GT(p, 0.0);  // full support
    }
  }
}
}  // namespace

TEST(Candidates, BvhTruncatedPmf) { checkBvhPmf(BvhSource::Mode::Truncated); }
TEST(Candidates, BvhDefensivePmf) { checkBvhPmf(BvhSource::Mode::Defensive); }
TEST(Candidates, BvhAdaptivePmf) { checkBvhPmf(BvhSource::Mode::Adaptive); }

// Every one of the 2^24 uniform numbers through the BVH source's draws (as
// Sampling.IndexPmfsAreExactOverEveryUniformNumber for the index maps): truncated, each
// emitter's count over R(x), or over all 400 emitters where R(x) is empty, is its pmf times
// 2^24 exactly (1/|R(x)| and 1/400 are not); defensive, the pmf is the mixture of those counts
// to within the float rounding of the mixture.
TEST(Candidates, BvhPmfsAreExactOverEveryUniformNumber) {
  BvhScene b(400, 9);
  constexpr uint32_t S = 1u << 24, M = 64;
  // A point whose |R(x)| (at least 3, not a power of two) does not divide 2^24, and one far
  // from every box.
  SurfacePoint sp;
  sp.valid = true;
  sp.n = Vec3(0, 1, 0);
  Vec3 rich(0.0f);
  uint32_t richCount = 0;
  {
    BvhSource src(b.set, b.tracer, b.io, BvhSource::Mode::Truncated, 0.125);
    BvhSource::Scratch scratch;
    for (int k = 0; k < 4000 && richCount == 0; ++k) {
      sp.x = Vec3(float(k % 20), float((k / 20) % 20), float(k / 400)) * 0.5f;
      const uint32_t c = src.prepare(sp, scratch).count;
      if (c >= 3 && (c & (c - 1)) != 0) rich = sp.x, richCount = c;
    }
  }
  ASSERT_GT(richCount, 0u) << "no point with |R(x)| that does not divide 2^24";
  for (auto mode : {BvhSource::Mode::Truncated, BvhSource::Mode::Defensive}) {
    BvhSource src(b.set, b.tracer, b.io, mode, 0.125);
    for (Vec3 x : {rich, Vec3(100.0f, 100.0f, 100.0f)}) {
      sp.x = x;
      BvhSource::Scratch scratch;
      const auto local = src.prepare(sp, scratch);
      // Counts over every number of candidate 0 (from the fallback in defensive mode) and of
      // candidates 32 to 63 (from R(x), through the block draw).
      auto count = [&](bool fallback, std::vector<double>& c) {
        c.assign(b.set.size(), 0);
        float u[32], pmf[32];
        uint32_t e[32];
        for (uint32_t k0 = 0; k0 < S; k0 += 32) {
          for (uint32_t j = 0; j < 32; ++j) u[j] = float(k0 + j) * 0x1p-24f;
          if (fallback)
            for (uint32_t j = 0; j < 32; ++j) e[j] = src.sample(local, 0, M, u[j], pmf[j]);
          else
            src.sampleBlock(local, 32, M, u, 32, e, pmf);
          for (uint32_t j = 0; j < 32; ++j) {
            ASSERT_EQ(pmf[j], src.pmf(local, e[j], M));
            c[e[j]] += 1;
          }
        }
      };
      std::vector<double> fromR, fromF;
      count(false, fromR);
      if (mode == BvhSource::Mode::Truncated) {
        for (uint32_t e = 0; e < b.set.size(); ++e)
          ASSERT_EQ(double(src.pmf(local, e, M)) * S, fromR[e]) << "|R(x)| " << local.count << " emitter " << e;
        continue;
      }
      count(true, fromF);
      const double nUni = std::lround(local.share * M);
      for (uint32_t e = 0; e < b.set.size(); ++e) {
        const double exact = ((M - nUni) * fromR[e] + nUni * fromF[e]) / (double(M) * S);
        ASSERT_NEAR(src.pmf(local, e, M), exact, 3e-7 * exact) << "|R(x)| " << local.count << " emitter " << e;
      }
    }
  }
}

// Adaptive mode: the fallback's share follows the light R(x) holds (all of it where no box holds
// the cube's centre, little deep inside boxes), is the same whatever the cache holds, and is
// never below 1/64.
TEST(Candidates, BvhAdaptiveShare) {
  BvhScene b(400, 9);
  BvhSource src(b.set, b.tracer, b.io, BvhSource::Mode::Adaptive, 0.125);
  BvhSource::Scratch s1, s2;
  double lo = 1, hi = 0;
  for (int k = 0; k < 200; ++k) {
    Sampler rng(5, 0, uint64_t(k), 0);
    SurfacePoint sp;
    sp.valid = true;
    sp.n = {0, 1, 0};
    sp.x = Vec3(rng.next(), rng.next(), rng.next()) * 12.0f - Vec3(1.0f);
    const auto a = src.prepare(sp, s1);
    const auto b2 = src.prepare(sp, s2);
    EXPECT_EQ(a.share, b2.share);
    EXPECT_GE(a.share, 1.0 / 64);
    EXPECT_LE(a.share, 1.0);
    lo = std::min(lo, a.share), hi = std::max(hi, a.share);
  }
  BvhSource::Scratch fresh;  // a cold cache gives the same share
  SurfacePoint sp;
  sp.valid = true;
  sp.x = {5, 5, 5};
  EXPECT_EQ(src.prepare(sp, fresh).share, src.prepare(sp, s1).share);
  EXPECT_LT(lo, 0.5) << "somewhere R(x) should hold most of the bound";
  EXPECT_EQ(hi, 1.0);
}

// sampleBlock equals sample() candidate by candidate (emitter and pmf, bit for bit) in every
// mode, with the uniform, power and tiles fallbacks, for points with and without relevant
// emitters, over blocks that start anywhere.
TEST(Candidates, BvhBlockEqualsOneAtATime) {
  BvhScene b(400, 9);
  using F = BvhSource::Fallback;
  for (auto mode : {BvhSource::Mode::Truncated, BvhSource::Mode::Defensive, BvhSource::Mode::Adaptive})
    for (F fallback : {F::Uniform, F::Power, F::Tiles}) {
      BvhSource src(b.set, b.tracer, b.io, mode, 0.125);
      if (fallback == F::Tiles) {
        BvhSource::FallbackSource tiles;
        tiles.tiles = std::make_unique<TileSource>(b.set, EmitterSelector::Kind::Power, 8, 64, 0.0);
        src.setFallback(fallback, std::move(tiles));
        src.beginFrame(FrameKey(3, 1));
      } else if (fallback == F::Power) {
        src.setFallback(fallback);
      }
      int empty = 0;
      for (Vec3 x : {Vec3(4.0f, 5.0f, 5.0f), Vec3(6.0f, 5.0f, 5.0f), Vec3(100.0f, 100.0f, 100.0f)}) {
        SurfacePoint sp;
        sp.valid = true;
        sp.x = x;
        sp.n = Vec3(0, 1, 0);
        BvhSource::Scratch scratch;
        auto local = src.prepare(sp, scratch);
        empty += local.count == 0 ? 1 : 0;
        for (uint32_t M : {1u, 8u, 40u, 77u}) {
          Sampler rng(5, 0, uint64_t(M), 0);
          std::vector<float> u(M);
          for (float& v : u) v = rng.next();
          u[0] = 0.0f, u[M - 1] = 0x1.fffffep-1f;  // the ends of [0, 1)
          for (uint32_t block : {7u, 32u}) {       // tails, and full 16-wide steps
            for (uint32_t i0 = 0; i0 < M; i0 += block) {
              const int n = int(std::min(M - i0, block));
              uint32_t e[32];
              float pmf[32];
              src.sampleBlock(local, i0, M, &u[i0], n, e, pmf);
              for (int j = 0; j < n; ++j) {
                float p;
                ASSERT_EQ(e[j], src.sample(local, i0 + uint32_t(j), M, u[i0 + uint32_t(j)], p))
                    << "M " << M << " i " << i0 + j;
                ASSERT_EQ(pmf[j], p);
              }
            }
          }
        }
      }
      EXPECT_EQ(empty, 1) << "one of the points should see no box";
    }
}

// The small-set path (at most 64 emitters: every box tested, the pmfs from a table) finds the
// same R(x) and draws the same emitters with the same pmfs, bit for bit, as the general one; in
// the one-at-a-time and block draws, lists longer and shorter than two vectors.
TEST(Candidates, BvhSmallSetEqualsGeneral) {
  using F = BvhSource::Fallback;
  for (int emitters : {5, 12, 40, 64})
    for (double threshold : {3e-4, 3e-6}) {  // large boxes, and boxes that hold the whole scene
      BvhScene b(emitters, 11);
      b.io.threshold = threshold;
      for (auto mode : {BvhSource::Mode::Truncated, BvhSource::Mode::Defensive, BvhSource::Mode::Adaptive})
        for (F fallback : {F::Uniform, F::Power}) {
          BvhSource small(b.set, b.tracer, b.io, mode, 0.125, true, true);
          BvhSource general(b.set, b.tracer, b.io, mode, 0.125, true, false);
          if (fallback == F::Power) small.setFallback(fallback), general.setFallback(fallback);
          uint32_t empty = 0, longest = 0;
          BvhSource::Scratch sa, sb;  // one per source: the small path's state carries over points
          for (uint32_t k = 0; k < 64; ++k) {
            Sampler pr(17, 0, k, 0);
            SurfacePoint sp;
            sp.valid = true;
            sp.x = Vec3(-2 + 14 * pr.next(), -2 + 14 * pr.next(), -2 + 14 * pr.next());
            if (k % 8 == 7) sp.x = Vec3(300.0f + float(k), 100.0f, 100.0f);  // far from every box
            sp.n = Vec3(0, 1, 0);
            const auto la = small.prepare(sp, sa), lb = general.prepare(sp, sb);
            ASSERT_EQ(la.count, lb.count) << "point " << k;
            for (uint32_t i = 0; i < la.count; ++i) ASSERT_EQ(la.relevant[i], lb.relevant[i]);
            ASSERT_EQ(la.share, lb.share);
            empty += la.count == 0, longest = std::max(longest, la.count);
            for (uint32_t M : {1u, 8u, 40u}) {
              Sampler rng(5, k, uint64_t(M), 0);
              std::vector<float> u(M);
              for (float& v : u) v = rng.next();
              u[0] = 0.0f, u[M - 1] = 0x1.fffffep-1f;  // the ends of [0, 1)
              for (uint32_t i0 = 0; i0 < M; i0 += 32) {
                const int n = int(std::min(M - i0, 32u));
                uint32_t ea[32], eb[32];
                float pa[32], pb[32];
                small.sampleBlock(la, i0, M, &u[i0], n, ea, pa);
                general.sampleBlock(lb, i0, M, &u[i0], n, eb, pb);
                for (int j = 0; j < n; ++j) {
                  ASSERT_EQ(ea[j], eb[j]) << emitters << " emitters, point " << k << ", M " << M << " i " << i0 + j;
                  ASSERT_EQ(pa[j], pb[j]);
                  ASSERT_EQ(pa[j], small.pmf(la, ea[j], M));
                }
              }
            }
          }
          EXPECT_GT(empty, 0u) << emitters;  // points with R(x) empty
          if (emitters >= 40 && threshold < 1e-5) {
            EXPECT_GT(longest, 16u) << emitters;  // lists past two AVX2 vectors
          }
        }
    }
}

// Unbiased reuse asks a domain's support through SourceSupport: for the truncated BVH source it
// must be "R(x_j) holds e, or R(x_j) is empty" (the influence boxes), for the defensive one
// every emitter.
TEST(Candidates, SourceSupportIsWherePmfIsPositive) {
  BvhScene b(400, 9);
  for (auto mode : {BvhSource::Mode::Truncated, BvhSource::Mode::Defensive, BvhSource::Mode::Adaptive}) {
    BvhSource src(b.set, b.tracer, b.io, mode, 0.125);
    tbb::enumerable_thread_specific<BvhSource::Scratch> scratch;
    const SourceSupport<BvhSource> support(src, scratch, 32, b.set, b.tracer, false);
    EXPECT_EQ(support.full(), mode != BvhSource::Mode::Truncated);
    std::vector<uint32_t> all(b.set.size());
    for (uint32_t e = 0; e < all.size(); ++e) all[e] = e;
    int outside = 0, emptyPoints = 0;
    for (int k = 0; k < 200; ++k) {
      Sampler rng(41, 0, uint64_t(k), 0);
      SurfacePoint sp;
      sp.valid = true, sp.n = Vec3(0, 1, 0);
      sp.x = Vec3(-2 + 14 * rng.next(), -2 + 14 * rng.next(), -2 + 14 * rng.next());
      std::vector<uint32_t> inBox;
      for (uint32_t e = 0; e < all.size(); ++e)
        if (src.boxes()[e].contains(sp.x)) inBox.push_back(e);
      emptyPoints += inBox.empty() ? 1 : 0;
      std::unique_ptr<bool[]> reached(new bool[all.size()]);
      for (size_t a0 = 0; a0 < all.size(); a0 += 65) {
        const int n = int(std::min<size_t>(65, all.size() - a0));
        LightSample y[65];
        for (int a = 0; a < n; ++a) y[a] = {all[a0 + size_t(a)], {0.25f, 0.25f}};
        support.reaches(sp, y, n, &reached[a0]);
      }
      for (uint32_t e = 0; e < all.size(); ++e) {
        const bool expect = mode != BvhSource::Mode::Truncated || inBox.empty() || src.boxes()[e].contains(sp.x);
        ASSERT_EQ(reached[e], expect) << "point " << k << " emitter " << e;
        outside += expect ? 0 : 1;
      }
    }
    if (mode == BvhSource::Mode::Truncated) {
      EXPECT_GT(outside, 0) << "some emitters should be outside the support";
      EXPECT_GT(emptyPoints, 0) << "some points should see no box";
    }
  }
}

TEST(Influence, BoxesScaleWithSceneNotWithEmission) {
  Scene s = scatteredEmitters(50, 4);
  Scene scaled = s, brighter = s;
  for (Vec3& p : scaled.positions) p = p * 3.0f;
  for (Material& m : brighter.materials) m.emission *= 7.0f;
  InfluenceOptions io;
  RayTracer t0(s), t1(scaled), t2(brighter);
  auto b0 = influenceBoxes(EmitterSet(s), io, t0), b1 = influenceBoxes(EmitterSet(scaled), io, t1),
       b2 = influenceBoxes(EmitterSet(brighter), io, t2);
  ASSERT_EQ(b0.size(), 50u);
  for (size_t i = 0; i < b0.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(b1[i].lo[a], 3 * b0[i].lo[a], 1e-3f * (1 + std::fabs(b1[i].lo[a])));
      EXPECT_NEAR(b1[i].hi[a], 3 * b0[i].hi[a], 1e-3f * (1 + std::fabs(b1[i].hi[a])));
      EXPECT_NEAR(b2[i].lo[a], b0[i].lo[a], 1e-4f * (1 + std::fabs(b0[i].lo[a])));
      EXPECT_NEAR(b2[i].hi[a], b0[i].hi[a], 1e-4f * (1 + std::fabs(b0[i].hi[a])));
    }
}

namespace {

const std::vector<UnbiasedCase>& cases() {
  static const std::vector<UnbiasedCase> c = {
      {"ris", {}, true},
      {"ris", {"candidates.source=power"}, true},
      {"restir", {"reuse.weights=unbiased"}, true},
      {"restir", {"reuse.weights=unbiased", "reuse.visibility=true"}, true},
      {"restir", {"reuse.weights=pairwise"}, true},
      {"restir", {"reuse.weights=support"}, true},
      {"ris", {"candidates.source=tiles", "tiles.size=16", "tiles.count=4"}, true},
      {"restir", {"candidates.source=tiles", "tiles.size=64", "reuse.weights=pairwise"}, true},
      {"restir-bvh", {"bvh.mode=defensive", "reuse.weights=pairwise", "bvh.threshold=0.01"}, true},
      {"restir-bvh", {"bvh.mode=defensive", "reuse.weights=unbiased", "bvh.threshold=0.01"}, true},
      {"restir-bvh", {"bvh.mode=adaptive", "reuse.weights=pairwise", "bvh.threshold=0.01"}, true},
      {"ris", {"candidates.source=bvh", "bvh.mode=adaptive"}, true},
      // The norm of the contribution as the target (target.channels), in RIS, both unbiased
      // reuse weights and the study's best unbiased configuration.
      {"ris", {"target.channels=norm"}, true},
      {"restir", {"reuse.weights=unbiased", "target.channels=norm"}, true},
      {"restir-bvh",
       {"bvh.mode=adaptive", "candidates.bsdf=2", "candidates.bsdf_near=4", "reuse.weights=pairwise",
        "reuse.temporal=false", "bvh.threshold=0.01", "target.channels=norm"},
       true},
      // Spatial reuse in passes (reuse.passes), each over the last one's reservoirs: both
      // unbiased weights in lanes, the balance heuristic pixel by pixel (with visibility), and
      // the best unbiased configuration with three passes.
      {"restir", {"reuse.weights=pairwise", "reuse.passes=2"}, true},
      {"restir", {"reuse.weights=unbiased", "reuse.passes=3"}, true},
      {"restir", {"reuse.weights=unbiased", "reuse.visibility=true", "reuse.passes=2"}, true},
      {"restir-bvh",
       {"bvh.mode=adaptive", "candidates.bsdf=2", "candidates.bsdf_near=4", "reuse.weights=pairwise",
        "reuse.temporal=false", "bvh.threshold=0.01", "target.channels=norm", "reuse.passes=3"},
       true},
      // The passes after the first only where the fallback's share is high
      // (reuse.passes_share): pairwise weights in lanes, the balance heuristic pixel by pixel.
      {"restir-bvh",
       {"bvh.mode=adaptive", "candidates.bsdf=2", "candidates.bsdf_near=4", "reuse.weights=pairwise",
        "reuse.temporal=false", "bvh.threshold=0.01", "reuse.passes=3", "reuse.passes_share=0.3"},
       true},
      {"restir-bvh",
       {"bvh.mode=defensive", "reuse.weights=unbiased", "bvh.threshold=0.01", "reuse.passes=2",
        "reuse.passes_share=0.5", "reuse.lanes=false"},
       true},
      {"restir", {}, false},
      {"restir", {"reuse.passes=2"}, false},
      {"restir-bvh", {"bvh.threshold=0.01"}, false},
  };
  return c;
}
}  // namespace

TEST(Unbiased, Cornell) {
  Scene s = loadBuiltin("cornell", {}, 16, 16);
  for (const auto& c : cases()) testAgainstReference(s, c, 96, 3, 8192);
}

TEST(Unbiased, SmallMess) {
  Scene s = loadBuiltin("mess", {{"emitters", "300"}}, 24, 14);
  for (const auto& c : cases()) testAgainstReference(s, c, 96, 3, 8192);
}

TEST(Unbiased, SmallCity) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 24, 14);
  for (const auto& c : cases()) testAgainstReference(s, c, 96, 3, 8192);
}

// The support weights (1/Z) give a neighbour's sample the weight M_j / Z however small its
// target there, so where neighbours' candidate pdfs differ much (the BVH source's, on city) a
// rare run carries a firefly: at 96 runs the image-mean t of restir-bvh + support on city was
// -5.4 without one, +1.7 at 384 runs with one. They are unbiased by construction; the test
// runs 384 seeds so that the runs' variance sees the tail.
TEST(Unbiased, SupportWeightsWithConcentratedCandidates) {
  const UnbiasedCase c{"restir-bvh", {"bvh.mode=defensive", "reuse.weights=support", "bvh.threshold=0.01"}, true};
  testAgainstReference(loadBuiltin("cornell", {}, 16, 16), c, 384, 3, 8192);
  testAgainstReference(loadBuiltin("mess", {{"emitters", "300"}}, 24, 14), c, 384, 3, 8192);
  testAgainstReference(loadBuiltin("city", {{"emitters", "1500"}}, 24, 14), c, 384, 3, 8192);
}

TEST(Unbiased, MovingCameraReprojection) {
  // The camera orbits 2 degrees per frame: temporal reuse must reproject, and the last frame
  // must still be unbiased against the reference of its own camera.
  Scene s = loadBuiltin("cornell", {}, 16, 16);
  testAgainstReference(s, {"restir", {"reuse.weights=unbiased"}, true}, 96, 4, 8192, 2.0f);
  testAgainstReference(s, {"restir-bvh", {"bvh.mode=defensive", "reuse.weights=unbiased"}, true}, 96, 4, 8192, 2.0f);
}

TEST(Restir, NoNonFiniteOver200Frames) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 32, 18);
  RayTracer tracer(s);
  EmitterSet emitters(s);
  for (const auto& c : cases()) {
    RenderSpec spec;
    spec.frames = 200;
    spec.sets = c.sets;
    spec.orbitDegPerFrame = 0.5f;
    Rendered r = renderWith(s, tracer, emitters, c.method, spec);
    for (const Vec3& p : r.mean.pixels) ASSERT_TRUE(isFinite(p)) << c.method;
  }
}

namespace {
/// Renders `method` with spec's keys plus `a`, then plus `b`, and expects the two images equal
/// bit for bit and not black; `what` names the case in messages.
void expectSameImage(const Scene& s, const char* method, RenderSpec spec, const std::string& a, const std::string& b,
                     const std::string& what) {
  RayTracer tracer(s);
  EmitterSet emitters(s);
  const std::vector<std::string> sets = spec.sets;
  spec.sets.push_back(a);
  Rendered first = renderWith(s, tracer, emitters, method, spec);
  spec.sets = sets;
  spec.sets.push_back(b);
  Rendered second = renderWith(s, tracer, emitters, method, spec);
  ASSERT_EQ(first.mean.pixels.size(), second.mean.pixels.size());
  int lit = 0;
  for (size_t i = 0; i < first.mean.pixels.size(); ++i)
    for (int ch = 0; ch < 3; ++ch) {
      ASSERT_EQ(first.mean.pixels[i][ch], second.mean.pixels[i][ch]) << what << " pixel " << i;
      lit += first.mean.pixels[i][ch] > 0;
    }
  EXPECT_GT(lit, int(first.mean.pixels.size() / 4)) << what;  // the comparison covered lit pixels
}
}  // namespace

// bvh.cache changes only how R(x) is found, never the image.
TEST(Restir, BvhCacheGivesTheSameImage) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 48, 27);
  RenderSpec spec;
  spec.frames = 3;
  for (const char* mode : {"bvh.mode=truncated", "bvh.mode=defensive", "bvh.mode=adaptive"}) {
    spec.sets = {mode};
    expectSameImage(s, "restir-bvh", spec, "bvh.cache=true", "bvh.cache=false", mode);
  }
}

// candidates.bsdf_rays=emitters-visible (the closest emitter, then a shadow ray to it) draws the
// BSDF candidates that rays into the whole scene draw: the same image, with full support (own
// BSDF candidates) and without (truncated boxes: the reuse weights' support test).
TEST(Restir, EmittersVisibleBsdfRaysGiveTheSameImage) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 48, 27);
  RenderSpec spec;
  spec.frames = 3;
  for (const char* mode : {"bvh.mode=truncated", "bvh.mode=adaptive"})
    for (const char* temporal : {"reuse.temporal=false", "reuse.temporal=true"}) {
      spec.sets = {mode, temporal, "candidates.bsdf=4", "reuse.weights=pairwise"};
      expectSameImage(s, "restir-bvh", spec, "candidates.bsdf_rays=scene", "candidates.bsdf_rays=emitters-visible",
                      std::string(mode) + ", " + temporal);
    }
}

// candidates.bsdf_bound skips a point's BSDF rays only where no candidate can pass the shared
// weights' cutoff (bsdfMayCount: a bound on p_B over each emitter), which leaves every
// reservoir as it was: the same image, with and without the bound, where the bound skips many
// points and traces others (both counted). A bound that skipped a point where some candidate
// counts would change that pixel's reservoir. `monkey` (6 emitters) with BSDF candidates near
// its emitters and everywhere, `atrium` (12), temporal reuse on and off, and a cutoff that
// lets more candidates count.
TEST(Restir, BsdfBoundGivesTheSameImage) {
  struct Case {
    const char* scene;
    std::vector<std::string> sets;
  };
  const std::vector<Case> all = {
      {"monkey", {"candidates.bsdf_near=4", "reuse.temporal=false"}},
      {"monkey", {"reuse.temporal=true"}},
      {"atrium", {"reuse.temporal=false"}},
      {"atrium", {"reuse.temporal=true", "candidates.bsdf_cutoff=0.02"}},
  };
  for (const Case& c : all) {
    Scene s = loadBuiltin(c.scene, {}, 64, 36);
    RenderSpec spec;
    spec.frames = 3;
    spec.sets = {"bvh.mode=adaptive", "candidates.bsdf=4", "reuse.weights=pairwise"};
    spec.sets.insert(spec.sets.end(), c.sets.begin(), c.sets.end());
    nlohmann::json stats;
    spec.stats = &stats;  // the last render's: with the bound
    const std::string what = std::string(c.scene) + " " + c.sets.back();
    expectSameImage(s, "restir-bvh", spec, "candidates.bsdf_bound=false", "candidates.bsdf_bound=true", what);
    const double with = stats.at("bsdf_points_fraction"), traced = stats.at("bsdf_traced_fraction");
    EXPECT_GT(traced, 0.02 * with) << what;
    EXPECT_LT(traced, 0.95 * with) << what;
  }
}

// reuse.passes_share: the passes after the first only at pixels whose fallback share s(x) is
// at least the key (defensive mode: s = 1/8 where R(x) holds emitters, 1 where it is empty).
// Below 1/8 every pixel runs every pass; above it only the pixels without R(x) do, so the
// image is neither the one-pass nor the all-pixels one; in lanes and pixel by pixel alike.
TEST(Restir, PassesShareChoosesThePixelsOfTheLaterPasses) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 61, 37);
  const std::vector<std::string> keys = {"bvh.mode=defensive", "reuse.weights=pairwise", "reuse.temporal=false",
                                         "bvh.threshold=0.05"};
  RenderSpec spec;
  spec.frames = 2;
  spec.sets = keys;
  spec.sets.push_back("reuse.passes=3");
  expectSameImage(s, "restir-bvh", spec, "reuse.passes_share=0", "reuse.passes_share=0.1", "below the share");
  spec.sets.push_back("reuse.passes_share=0.2");
  expectSameImage(s, "restir-bvh", spec, "reuse.lanes=true", "reuse.lanes=false", "lanes, partial passes");
  // The partial image against three passes everywhere and one pass.
  RayTracer tracer(s);
  EmitterSet emitters(s);
  auto render = [&](std::vector<std::string> more, nlohmann::json* stats = nullptr) {
    RenderSpec r = spec;
    r.sets = keys;
    r.sets.insert(r.sets.end(), more.begin(), more.end());
    r.stats = stats;
    return renderWith(s, tracer, emitters, "restir-bvh", r);
  };
  nlohmann::json stats;
  const Rendered partial = render({"reuse.passes=3", "reuse.passes_share=0.2"}, &stats);
  const double empty = stats.at("relevant_empty_fraction");
  EXPECT_GT(empty, 0.05);
  EXPECT_LT(empty, 0.95);
  const Rendered all = render({"reuse.passes=3"}), one = render({"reuse.passes=1"});
  auto differ = [](const Vec3& a, const Vec3& b) { return a.x != b.x || a.y != b.y || a.z != b.z; };
  int fromAll = 0, fromOne = 0;
  for (size_t i = 0; i < partial.mean.pixels.size(); ++i) {
    fromAll += differ(partial.mean.pixels[i], all.mean.pixels[i]);
    fromOne += differ(partial.mean.pixels[i], one.mean.pixels[i]);
  }
  EXPECT_GT(fromAll, 20);
  EXPECT_GT(fromOne, 20);
}

TEST(Restir, SplitStageTimerSharesTheStagesTime) {
  // A step without cycles leaves the stage all its time; a step with more cycles than the
  // threads had takes it all (clamped), never more. The two parts always add up to the time.
  auto busy = [] {
    const auto t0 = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(2)) {
    }
  };
  SplitStageTimer none;
  busy();
  double stage = 0, step = 0;
  none.finish(0, 2, stage, step);
  EXPECT_EQ(step, 0.0);
  EXPECT_GE(stage, 2.0);
  SplitStageTimer all;
  busy();
  double stage2 = 0, step2 = 0;
  all.finish(UINT64_MAX / 4, 1, stage2, step2);
  EXPECT_EQ(stage2, 0.0);
  EXPECT_GE(step2, 2.0);
}

TEST(Restir, LanesGiveTheSameImage) {
  // Temporal and spatial reuse in SIMD lanes (reuse.lanes=true: neighbour keys, reservoirs and
  // domains gathered 16 pixels at a time, combineLanes) against the same combinations pixel by
  // pixel (combineReservoirs), with a moving camera and sky pixels: biased, and the unbiased
  // weights with their lanes forms on a full-support source.
  // The candidate reservoirs too (StreamingLanes against one reservoir per pixel), also with
  // M = 40, whose candidates span two blocks of 32, and in defensive mode, whose blocks start
  // with uniform candidates.
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 61, 37);
  RenderSpec spec;
  spec.frames = 4;
  spec.orbitDegPerFrame = 2.0f;
  for (const char* method : {"restir", "restir-bvh"})
    expectSameImage(s, method, spec, "reuse.lanes=true", "reuse.lanes=false", method);
  spec.sets = {"candidates.count=40"};
  for (const char* method : {"restir", "restir-bvh"})
    expectSameImage(s, method, spec, "reuse.lanes=true", "reuse.lanes=false", std::string(method) + " M = 40");
  spec.sets = {"candidates.count=40", "bvh.mode=defensive"};
  expectSameImage(s, "restir-bvh", spec, "reuse.lanes=true", "reuse.lanes=false", "restir-bvh defensive M = 40");
  for (const char* weights : {"reuse.weights=pairwise", "reuse.weights=unbiased"}) {
    spec.sets = {weights};
    expectSameImage(s, "restir", spec, "reuse.lanes=true", "reuse.lanes=false", weights);
  }
  // BSDF candidates, drawn with each lane's light candidates and streamed after them: with
  // full support (defensive, reuse in lanes too) and without (truncated, reuse pixel by pixel).
  for (const char* mode : {"bvh.mode=defensive", "bvh.mode=truncated"}) {
    spec.sets = {"candidates.count=40", "candidates.bsdf=3", "reuse.weights=pairwise", mode};
    expectSameImage(s, "restir-bvh", spec, "reuse.lanes=true", "reuse.lanes=false", std::string(mode) + " + bsdf");
  }
  // Spatial reuse only: the BSDF candidates in the reused reservoir (the default, with a
  // cutoff that sends many light candidates' visibility rays), and each pixel's own (a second
  // reservoir), temporal reuse on and off.
  spec.sets = {"candidates.count=40", "candidates.bsdf=3",    "reuse.weights=pairwise",
               "bvh.mode=defensive",  "reuse.temporal=false", "candidates.bsdf_cutoff=0.01"};
  expectSameImage(s, "restir-bvh", spec, "reuse.lanes=true", "reuse.lanes=false", "shared BSDF candidates");
  for (const char* temporal : {"reuse.temporal=false", "reuse.temporal=true"}) {
    spec.sets = {"candidates.count=40", "candidates.bsdf=3",         "reuse.weights=pairwise",
                 "bvh.mode=defensive",  "candidates.bsdf_reuse=own", temporal};
    expectSameImage(s, "restir-bvh", spec, "reuse.lanes=true", "reuse.lanes=false",
                    std::string("own BSDF candidates, ") + temporal);
  }
  // BSDF candidates only near an emitter (candidates.bsdf_near): lanes with and without them in
  // one block, temporal reuse on and off.
  for (const char* temporal : {"reuse.temporal=false", "reuse.temporal=true"}) {
    spec.sets = {"candidates.count=40",    "candidates.bsdf=3", "candidates.bsdf_near=3",
                 "reuse.weights=pairwise", "bvh.mode=adaptive", temporal};
    expectSameImage(s, "restir-bvh", spec, "reuse.lanes=true", "reuse.lanes=false",
                    std::string("BSDF candidates near emitters, ") + temporal);
  }
}

// Images are a function of (seed, frame, pixel, sample, dimension): the same under every
// schedule of tests/schedules.h (TBB's auto partitioner alone cuts the tiles differently from
// run to run, as threads steal work).
TEST(Restir, SameImageWithAnyThreadsAndTiles) {
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 40, 24);
  RayTracer tracer(s);
  EmitterSet emitters(s);
  // The estimators of cases(), and the light-tree sources: the grid's cells are made by
  // whichever thread reaches them first (under TSan too: scripts/reliability.sh runs Restir.*).
  std::vector<UnbiasedCase> all = cases();
  all.push_back({"restir", {"candidates.source=tree", "reuse.weights=pairwise"}, true});
  all.push_back({"restir", {"candidates.source=grid", "grid.cell=2"}, true});
  all.push_back({"restir-bvh", {"bvh.mode=defensive", "bvh.fallback=grid", "reuse.weights=unbiased"}, true});
  for (const auto& c : all) {
    RenderSpec spec;
    spec.frames = 3;
    spec.sets = c.sets;
    std::vector<Rendered> images;
    forEachSchedule([&](const Schedule&) { images.push_back(renderWith(s, tracer, emitters, c.method, spec)); });
    for (size_t k = 1; k < images.size(); ++k) {
      const Image &a = images[0].mean, &b = images[k].mean;
      ASSERT_EQ(a.pixels.size(), b.pixels.size());
      for (size_t i = 0; i < a.pixels.size(); ++i)
        for (int ch = 0; ch < 3; ++ch)
          ASSERT_EQ(a.pixels[i][ch], b.pixels[i][ch])
              << c.method << " " << ::testing::PrintToString(c.sets) << " threads " << kSchedules[k].threads
              << " grain " << kSchedules[k].grain << " pixel " << i;
    }
  }
}
