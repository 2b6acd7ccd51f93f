// The SIMD kernels (src/simd) on every target of this machine against the scalar code they
// stand in for, bit for bit: the kernels of the random streams, the candidates' numbers and
// weights, the influence boxes, and whole images of every estimator that runs kernels.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "core/counters.h"
#include "core/error.h"
#include "core/rng.h"
#include "core/sampling.h"
#include "estimators/bsdf_bound.h"
#include "estimators/resampling.h"
#include "estimators/reuse_weights.h"
#include "render_helpers.h"
#include "simd/kernels.h"
#include "simd/targets.h"
#include "simd_targets.h"
#include "unbiased_harness.h"

using namespace restir;
using namespace restir::test;

namespace {
/// Equal as bits (NaN equals NaN of the same payload; -0 differs from +0).
bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof(float)) == 0; }
}  // namespace

TEST(Simd, PinsEveryAvailableTarget) {
  const std::vector<std::string> targets = simd::availableTargets();
  ASSERT_GE(targets.size(), 2u);
  EXPECT_EQ(targets.back(), "scalar");
  forEachSimdTarget([&](const std::string& t) {
    EXPECT_EQ(simd::currentTarget(), t);
    EXPECT_EQ(simd::scalarPinned(), t == "scalar");
  });
  EXPECT_EQ(simd::currentTarget(), targets.front());  // restored: the best
  try {
    simd::pin("mmx");
    FAIL() << "an unknown target must be refused";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("mmx"), std::string::npos) << what;
    EXPECT_NE(what.find("scalar"), std::string::npos) << what;  // the choices are listed
  }
  EXPECT_EQ(simd::currentTarget(), targets.front());
}

TEST(Simd, HashesEqualSamplerHash) {
  // Blocks of every length from any dimension, those that wrap past 2^32 - 1 too.
  forEachSimdTarget([&](const std::string&) {
    for (int t = 0; t < 300; ++t) {
      Sampler pick(41, 0, uint64_t(t), 0);
      const uint64_t key = Sampler::keyOf(FrameKey(7, uint32_t(t)), uint64_t(t) * 977, 2);
      const uint32_t d0 = t % 3 == 0 ? 0xffffffffu - pick.nextIndex(80) : pick.nextIndex(1u << 30);
      const int n = 1 + int(pick.nextIndex(130));
      std::vector<uint64_t> h(size_t(n) + 1, 7);
      Sampler rng = Sampler::resume(key, d0);
      rng.nextHashes(h.data(), n);
      for (int i = 0; i < n; ++i) ASSERT_EQ(h[i], Sampler::hash(key, d0 + uint32_t(i))) << "n " << n << " i " << i;
      ASSERT_EQ(h[size_t(n)], 7u);  // nothing written past n
      ASSERT_EQ(rng.dimension(), d0 + uint32_t(n));
    }
  });
}

TEST(Simd, DiscOffsetsLanesEqualScalar) {
  // Every lane count and k from random streams, dimensions near 2^32 too: the lanes in use get
  // discOffsetsOf's points of their stream's next dimension, bit for bit, and only their
  // dimensions move on.
  forEachSimdTarget([&](const std::string& target) {
    for (int t = 0; t < 200; ++t) {
      Sampler pick(43, 0, uint64_t(t), 0);
      const int lanes = 1 + int(pick.nextIndex(kDiscLanes)), k = 1 + int(pick.nextIndex(64));
      alignas(64) uint64_t key[kDiscLanes];
      alignas(64) uint32_t dim[kDiscLanes], dim0[kDiscLanes];
      for (int l = 0; l < kDiscLanes; ++l) {
        key[l] = Sampler::keyOf(FrameKey(9, uint32_t(t)), uint64_t(t) * 131 + uint64_t(l), 3);
        dim[l] = dim0[l] = t % 4 == 0 ? 0xffffffffu - pick.nextIndex(3) : pick.nextIndex(1u << 20);
      }
      alignas(64) float dx[64][kDiscLanes], dy[64][kDiscLanes];
      sampleDiscOffsetsLanes(key, dim, lanes, k, dx, dy);
      for (int l = 0; l < kDiscLanes; ++l) {
        ASSERT_EQ(dim[l], l < lanes ? dim0[l] + 1 : dim0[l]) << target << " lane " << l;
        if (l >= lanes) continue;
        discOffsetsOf(Sampler::hash(key[l], dim0[l]), k, [&](int i, float x, float y) {
          ASSERT_TRUE(sameBits(dx[i][l], x) && sameBits(dy[i][l], y)) << target << " lane " << l << " point " << i;
        });
      }
    }
  });
}

TEST(Simd, CandidateNumbersAndWeightsEqualScalar) {
  forEachSimdTarget([&](const std::string&) {
    for (int t = 0; t < 300; ++t) {
      Sampler rng(43, 0, uint64_t(t), 0);
      const int nb = 1 + int(rng.nextIndex(70));
      std::vector<uint64_t> h(2 * size_t(nb));
      rng.nextHashes(h.data(), 2 * nb);
      std::vector<float> uE(nb + 1, -1), bx(nb + 1, -1), by(nb + 1, -1), uR(nb + 1, -1);
      if (simd::candidateNumbers(h.data(), nb, uE.data(), bx.data(), by.data(), uR.data())) {
        for (int j = 0; j < nb; ++j) {
          const Vec2 b = sampleTriangleUniform(Sampler::second(h[2 * j]), Sampler::first(h[2 * j + 1]));
          ASSERT_TRUE(sameBits(uE[j], Sampler::first(h[2 * j])));
          ASSERT_TRUE(sameBits(uR[j], Sampler::second(h[2 * j + 1])));
          ASSERT_TRUE(sameBits(bx[j], b.x)) << j;
          ASSERT_TRUE(sameBits(by[j], b.y)) << j;
        }
        ASSERT_EQ(uE[nb], -1.0f);
        ASSERT_EQ(by[nb], -1.0f);
      }
      // Weights with zero, negative and NaN targets.
      std::vector<float> pHat(nb), pmf(nb), area(nb), w(nb + 1, -1);
      for (int j = 0; j < nb; ++j) {
        const float k = rng.next();
        pHat[j] = k < 0.1f ? 0.0f : (k < 0.15f ? -1.0f : (k < 0.18f ? std::nanf("") : 10 * rng.next()));
        pmf[j] = 1e-4f + rng.next(), area[j] = 1e-3f + rng.next();
      }
      const float invM = 1.0f / float(1 + rng.nextIndex(64));
      if (simd::risWeights(pHat.data(), pmf.data(), area.data(), invM, nb, w.data())) {
        for (int j = 0; j < nb; ++j) {
          const float ref = pHat[j] > 0 ? pHat[j] * invM * area[j] / pmf[j] : 0.0f;
          ASSERT_TRUE(sameBits(w[j], ref)) << j << ": " << w[j] << " vs " << ref;
        }
        ASSERT_EQ(w[nb], -1.0f);
      }
      // Both techniques' weights (BSDF densities, some zero), as Restir's scalar loop forms them.
      std::vector<float> pB(nb), wB(nb + 1, -1);
      for (int j = 0; j < nb; ++j) pB[j] = rng.next() < 0.2f ? 0.0f : 5 * rng.next();
      const float M = float(1 + rng.nextIndex(64)), N = float(1 + rng.nextIndex(16));
      if (simd::bothWeights(pHat.data(), pmf.data(), area.data(), pB.data(), M, N, nb, wB.data())) {
        for (int j = 0; j < nb; ++j) {
          const float ref = pHat[j] > 0 ? pHat[j] / (M * (pmf[j] / area[j]) + N * pB[j]) : 0.0f;
          ASSERT_TRUE(sameBits(wB[j], ref)) << j << ": " << wB[j] << " vs " << ref;
        }
        ASSERT_EQ(wB[nb], -1.0f);
      }
    }
  });
}

TEST(Simd, BoxFilterAndListDrawsEqualScalar) {
  forEachSimdTarget([&](const std::string&) {
    for (int t = 0; t < 200; ++t) {
      Sampler rng(47, 0, uint64_t(t), 0);
      const uint32_t n = rng.nextIndex(90);
      const size_t stride = (n + 15) / 16 * 16;
      std::vector<float> bounds(6 * stride, 0.0f);
      std::vector<uint32_t> ids(n);
      for (uint32_t i = 0; i < n; ++i) {
        ids[i] = rng.nextIndex(100000);
        for (int a = 0; a < 3; ++a) {
          const float lo = rng.next(), hi = lo + rng.next();
          bounds[a * stride + i] = lo, bounds[(3 + a) * stride + i] = hi;
        }
      }
      const float x[3] = {1.5f * rng.next(), 1.5f * rng.next(), t % 5 == 0 ? bounds[0] : 1.5f * rng.next()};
      std::vector<uint32_t> expected;
      for (uint32_t i = 0; i < n; ++i) {
        bool in = true;
        for (int a = 0; a < 3; ++a) in = in && x[a] >= bounds[a * stride + i] && x[a] <= bounds[(3 + a) * stride + i];
        if (in) expected.push_back(ids[i]);
      }
      std::vector<uint32_t> out(n + 16);
      uint32_t count = 0;
      if (simd::boxesContaining(bounds.data(), stride, ids.data(), n, x, out.data(), &count)) {
        ASSERT_EQ(count, expected.size());
        for (uint32_t i = 0; i < count; ++i) ASSERT_EQ(out[i], expected[i]);
      }
    }
  });
}

TEST(Simd, ListDrawsEqualScalar) {
  // The kernel behind the BVH source's draws from R(x) against ListIndex::sample and pmf, at
  // lengths that divide 2^24 and that do not, up to 2^24, with the largest number below 1 (the
  // clamp).
  forEachSimdTarget([&](const std::string&) {
    Sampler rng(93, 0, 0, 0);
    std::vector<uint32_t> sizes{1, 2, 3, 7, 4096, 5000, 24000, 1000003, (1u << 24) - 1, 1u << 24};
    for (int t = 0; t < 40; ++t) sizes.push_back(1 + rng.nextIndex(t < 20 ? 5000 : 1u << 24));
    std::vector<uint32_t> list(1u << 24);  // every list is a prefix of this one
    for (uint32_t i = 0; i < list.size(); ++i) list[i] = i * 3u + 1u;
    for (uint32_t listSize : sizes) {
      const ListIndex index(listSize);
      const int m = 1 + int(rng.nextIndex(70));
      std::vector<float> u(m), pmf(m + 1, -1);
      for (float& v : u) v = rng.next();
      u[0] = 0.99999994f;
      if (m > 1) u[1] = 0.0f;
      std::vector<uint32_t> e(m + 1, 7);
      if (!simd::drawFromList(list.data(), index, u.data(), m, e.data(), pmf.data())) continue;
      for (int j = 0; j < m; ++j) {
        const uint32_t at = index.sample(u[j]);
        ASSERT_EQ(e[j], list[at]) << listSize << " " << j;
        ASSERT_EQ(pmf[j], index.pmf(at)) << listSize << " " << j;
      }
      ASSERT_EQ(e[m], 7u);
      ASSERT_EQ(pmf[m], -1.0f);
    }
  });
}

TEST(Simd, ShortListDrawsEqualScalar) {
  // The small-set source's draws (the first ones uniform over all emitters, the others from a
  // list; lists and pmf tables of at most two vectors looked up in registers, longer ones
  // gathered) against UniformIndex's and ListIndex's sample and the table, at every list length
  // to 40 and a few longer, tables short and long, with both ends of [0, 1); nothing written past
  // the block. Arrays padded to kShortList entries, as the contract asks.
  forEachSimdTarget([&](const std::string&) {
    Sampler rng(94, 0, 0, 0);
    std::vector<uint32_t> sizes;
    for (uint32_t c = 0; c <= 40; ++c) sizes.push_back(c);
    for (uint32_t c : {63u, 64u, 1000u, 24000u}) sizes.push_back(c);
    for (uint32_t count : sizes)
      for (uint32_t tableSize : {8u, 16u, 17u, 32u, 64u, 30000u}) {
        std::vector<uint32_t> list(std::max(count, simd::kShortList), 0u);
        std::vector<float> table(std::max(tableSize, simd::kShortList), 0.0f);
        for (float& p : table) p = rng.next();
        for (uint32_t i = 0; i < count; ++i) list[i] = rng.nextIndex(tableSize);
        const int m = 1 + int(rng.nextIndex(70));
        // From all: none, some, every one (the only choice for an empty list).
        const int fromAll = count == 0 ? m : int(rng.nextIndex(uint32_t(m) + 1));
        std::vector<float> u(m), pmf(m + 1, -1);
        for (float& v : u) v = rng.next();
        u[0] = 0.99999994f;
        if (m > 1) u[1] = 0.0f;
        std::vector<uint32_t> e(m + 1, 7);
        if (!simd::shortList(list.data(), count, fromAll, tableSize, table.data(), tableSize, u.data(), m, e.data(),
                             pmf.data()))
          continue;
        for (int j = 0; j < m; ++j) {
          const uint32_t want = j < fromAll ? ListIndex(tableSize).sample(u[j]) : list[ListIndex(count).sample(u[j])];
          ASSERT_EQ(e[j], want) << count << " " << tableSize << " " << j;
          ASSERT_EQ(pmf[j], table[want]) << count << " " << tableSize << " " << j;
        }
        ASSERT_EQ(e[m], 7u);
        ASSERT_EQ(pmf[m], -1.0f);
      }
  });
}

namespace {
/// An index map's sampleBlock (its SIMD kernel) against its sample and pmf, number by number,
/// for up to 70 numbers from rng with both ends of [0, 1), writing nothing past the block.
template <class Map>
void expectBlockEqualsOneByOne(const Map& map, Sampler& rng, uint32_t count) {
  const int m = 1 + int(rng.nextIndex(70));
  std::vector<float> u(m), pmf(m + 1, -1);
  for (float& v : u) v = rng.next();
  u[0] = 0.99999994f;  // the largest number below 1: the clamp
  if (m > 1) u[1] = 0.0f;
  std::vector<uint32_t> e(m + 1, 7);
  map.sampleBlock(u.data(), m, e.data(), pmf.data());
  for (int j = 0; j < m; ++j) {
    ASSERT_EQ(e[j], map.sample(u[j])) << count << " " << j;
    ASSERT_EQ(pmf[j], map.pmf(e[j])) << count << " " << j;
  }
  ASSERT_EQ(e[m], 7u);
  ASSERT_EQ(pmf[m], -1.0f);
  if constexpr (requires { map.pmfBlock(e.data(), m, pmf.data()); }) {
    // The pmfs of given indices (the block's, shuffled, and the last index), the same.
    std::vector<uint32_t> idx(e.begin(), e.begin() + m);
    for (int j = m - 1; j > 0; --j) std::swap(idx[size_t(j)], idx[rng.nextIndex(uint32_t(j + 1))]);
    idx[0] = count - 1;
    std::fill(pmf.begin(), pmf.end(), -1.0f);
    map.pmfBlock(idx.data(), m, pmf.data());
    for (int j = 0; j < m; ++j) ASSERT_EQ(pmf[j], map.pmf(idx[j])) << count << " index " << idx[j];
    ASSERT_EQ(pmf[m], -1.0f);
  }
}
}  // namespace

TEST(Simd, BsdfBoundEqualsScalar) {
  // The BSDF bound's kernel against its scalar loop (which stops at the first emitter that may
  // count) at random points near and far from random emitters, one- and two-sided, for sets of
  // 1 emitter (each emitter's own answer) to 64 (partial vectors, several vectors), points on
  // an emitter's plane and at its centroid among them. Both answers must occur often.
  int answers[2] = {0, 0};
  forEachSimdTarget([&](const std::string&) {
    Sampler rng(95, 0, 0, 0);
    auto vec = [&](float s) { return Vec3((rng.next() - 0.5f) * s, (rng.next() - 0.5f) * s, (rng.next() - 0.5f) * s); };
    for (uint32_t count : {1u, 2u, 7u, 15u, 16u, 17u, 33u, 64u})
      for (int trial = 0; trial < 400; ++trial) {
        EmitterSet set;
        set.emitters.resize(count);
        for (Emitter& em : set.emitters) {
          const float size = std::exp2(rng.next() * 6.0f - 3.0f);
          em.p0 = vec(8.0f), em.e1 = vec(size), em.e2 = vec(size);
          const Vec3 c = cross(em.e1, em.e2);
          em.n = normalize(c);
          em.setArea(0.5f * length(c), rng.next() < 0.3f);
        }
        BsdfBound bound;
        bound.build(set);
        ASSERT_EQ(bound.size(), count);
        std::vector<float> pmf((count + 15) / 16 * 16, 0.0f);
        for (uint32_t e = 0; e < count; ++e) pmf[e] = (0.05f + rng.next()) / float(count);
        const Emitter& near = set.emitters[rng.nextIndex(count)];
        Vec3 x = near.centroid() + vec(std::exp2(rng.next() * 8.0f - 4.0f));
        if (trial % 20 == 0) x = near.centroid();
        if (trial % 20 == 1) x = near.point({rng.next() * 0.5f, rng.next() * 0.5f}) + near.e1 * 3.0f;  // its plane
        const Vec3 n = normalize(vec(2.0f) + Vec3(0.0f, 0.0f, 1e-3f));
        const float lightSide = 0.1f * 32.0f * kPi, bsdfSide = 1.001f * 0.9f * 4.0f;
        const bool want = bound.mayCountScalar(x, n, lightSide, bsdfSide, [&](uint32_t e) { return pmf[e]; });
        ASSERT_EQ(bound.mayCount(x, n, lightSide, bsdfSide, pmf.data()), want) << count << " " << trial;
        ++answers[want];
      }
  });
  EXPECT_GT(answers[0], 500);
  EXPECT_GT(answers[1], 500);
}

namespace {
/// n random emitters in front of the points randomLanes makes, a third two-sided.
EmitterSet randomEmitters(Sampler& rng, uint32_t n) {
  auto vec = [&](float s) { return Vec3((rng.next() - 0.5f) * s, (rng.next() - 0.5f) * s, (rng.next() - 0.5f) * s); };
  EmitterSet set;
  set.emitters.resize(n);
  for (Emitter& em : set.emitters) {
    em.p0 = vec(6.0f) + Vec3(0.0f, 0.0f, 4.0f), em.e1 = vec(1.0f), em.e2 = vec(1.0f), em.Le = Vec3(1.0f) + vec(1.0f);
    const Vec3 c = cross(em.e1, em.e2);
    em.n = normalize(c);
    em.setArea(0.5f * length(c), rng.next() < 0.3f);
  }
  return set;
}

/// Random lanes of a combination over emitters [0, n): 1 to 12 slots, each lane's slots in use
/// or not (slot 0 always), M of 0 in some, samples absent (emitter UINT32_MAX) in some, W of 0,
/// negative or NaN in some; receivers and domains at random points.
std::unique_ptr<CombineLanes> randomLanes(Sampler& rng, uint32_t n, int lanes) {
  auto vec = [&](float s) { return Vec3((rng.next() - 0.5f) * s, (rng.next() - 0.5f) * s, (rng.next() - 0.5f) * s); };
  auto in = std::make_unique<CombineLanes>();
  in->lanes = lanes, in->slots = 1 + int(rng.nextIndex(12)), in->domains = true;
  auto point = [&](float* x, float* nrm, float* albedo, int l) {
    const Vec3 p = vec(4.0f), nv = normalize(vec(2.0f) + Vec3(0.0f, 0.0f, 0.5f)), a = Vec3(0.5f) + vec(0.5f);
    for (int c = 0; c < 3; ++c) x[c * kLanes + l] = p[c], nrm[c * kLanes + l] = nv[c], albedo[c * kLanes + l] = a[c];
  };
  for (int l = 0; l < kLanes; ++l) {
    point(in->x[0], in->n[0], in->albedo[0], l);
    in->key[l] = Sampler(97, 0, uint64_t(l), 0).key(), in->dim[l] = rng.nextIndex(100);
  }
  for (int i = 0; i < in->slots; ++i) {
    CombineLanes::Slot& s = in->slot[i];
    for (int l = 0; l < kLanes; ++l) {
      s.use[l] = i == 0 || rng.next() < 0.8f;
      s.M[l] = rng.next() < 0.1f ? 0.0f : float(1 + rng.nextIndex(20));
      s.emitter[l] = rng.next() < 0.1f ? UINT32_MAX : rng.nextIndex(n);
      s.bx[l] = 0.5f * rng.next(), s.by[l] = 0.5f * rng.next();
      const float w = rng.next();
      s.W[l] = w < 0.05f ? 0.0f : w < 0.08f ? -w : w < 0.1f ? std::nanf("") : 10.0f * w;
      s.pHat[l] = rng.next() < 0.1f ? 0.0f : rng.next();
      point(s.x[0], s.n[0], s.albedo[0], l);
    }
  }
  return in;
}
}  // namespace

TEST(Simd, PairwiseWeightsEqualScalar) {
  // Pairwise MIS in lanes (the kernel that makes every slot's weight in one pass) against its
  // scalar code, bit for bit, on random inputs (randomLanes, samples that count or not, pHat_q
  // of 0 in some, lanes with one input: weight 1); and the same count of target evaluations.
  const ReuseWeight& pairwise = reuseWeight("pairwise");
  ASSERT_NE(pairwise.lanes, nullptr);
  Sampler rng(96, 0, 0, 0);
  EmitterSet set = randomEmitters(rng, 40);
  for (int trial = 0; trial < 300; ++trial) {
    set.target = trial % 2 ? TargetChannels::Norm : TargetChannels::Luminance;  // both scores
    const auto in = randomLanes(rng, 40, kLanes);
    alignas(64) float count[kLanes] = {}, Msum[kLanes] = {}, pHatQ[CombineLanes::kSlots][kLanes];
    alignas(64) uint32_t sample[CombineLanes::kSlots][kLanes];
    for (int i = 0; i < in->slots; ++i)
      for (int l = 0; l < kLanes; ++l) {
        const CombineLanes::Slot& s = in->slot[i];
        sample[i][l] = s.emitter[l] != UINT32_MAX && rng.next() < 0.9f;
        pHatQ[i][l] = rng.next() < 0.2f ? 0.0f : rng.next();
        if (s.use[l]) count[l] += 1.0f, Msum[l] += s.M[l];
      }
    const LaneWeightContext ctx{*in, set, Msum, count, pHatQ, sample};
    alignas(64) float want[CombineLanes::kSlots][kLanes], got[CombineLanes::kSlots][kLanes];
    simd::pin("scalar");
    const uint64_t evals0 = localCounters().targetEvals;
    pairwise.lanes(ctx, want);
    const uint64_t wantEvals = localCounters().targetEvals - evals0;
    forEachSimdTarget([&](const std::string&) {
      const uint64_t e0 = localCounters().targetEvals;
      pairwise.lanes(ctx, got);
      ASSERT_EQ(localCounters().targetEvals - e0, wantEvals) << trial;
      for (int i = 0; i < in->slots; ++i)
        for (int l = 0; l < kLanes; ++l)
          ASSERT_TRUE(sameBits(got[i][l], want[i][l]))
              << trial << " slot " << i << " lane " << l << ": " << got[i][l] << " against " << want[i][l];
    });
  }
}

TEST(Simd, CombineLanesEqualScalar) {
  // A whole combination in lanes (its inputs' pass and its resampling pass, with each weight of
  // the registry that has a lanes form) against the scalar code, bit for bit: every reservoir
  // (sample, W, M, pHat) of random lanes (randomLanes: NaN and negative W, absent samples, M
  // of 0, 1 to 16 lanes in use), and the same count of target evaluations.
  Sampler rng(98, 0, 0, 0);
  EmitterSet set = randomEmitters(rng, 40);
  int kept = 0;
  for (const ReuseWeight& weight : reuseWeights()) {
    if (!weight.lanes) continue;
    SCOPED_TRACE("reuse.weights=" + weight.name);
    for (int trial = 0; trial < 200; ++trial) {
      set.target = trial % 2 ? TargetChannels::Norm : TargetChannels::Luminance;  // both scores
      const auto in = randomLanes(rng, 40, 1 + int(rng.nextIndex(kLanes)));
      Reservoir want[kLanes], got[kLanes];
      simd::pin("scalar");
      const uint64_t evals0 = localCounters().targetEvals;
      combineLanes(*in, set, weight, want);
      const uint64_t wantEvals = localCounters().targetEvals - evals0;
      for (int l = 0; l < in->lanes; ++l) kept += want[l].y.valid();
      forEachSimdTarget([&](const std::string&) {
        const uint64_t e0 = localCounters().targetEvals;
        combineLanes(*in, set, weight, got);
        ASSERT_EQ(localCounters().targetEvals - e0, wantEvals) << trial;
        for (int l = 0; l < in->lanes; ++l) {
          ASSERT_EQ(got[l].y.emitter, want[l].y.emitter) << trial << " lane " << l;
          ASSERT_TRUE(sameBits(got[l].y.b.x, want[l].y.b.x) && sameBits(got[l].y.b.y, want[l].y.b.y)) << trial;
          ASSERT_TRUE(sameBits(got[l].W, want[l].W))
              << trial << " lane " << l << ": " << got[l].W << " against " << want[l].W;
          ASSERT_TRUE(sameBits(got[l].M, want[l].M) && sameBits(got[l].pHat, want[l].pHat)) << trial << " lane " << l;
        }
      });
    }
  }
  EXPECT_GT(kept, 1000);  // most lanes keep a sample: the resampling is exercised
}

TEST(Simd, UniformIndicesEqualScalar) {
  // The kernels behind UniformIndex::sampleBlock and pmfBlock, at sizes that divide 2^24 and
  // that do not.
  forEachSimdTarget([&](const std::string&) {
    for (uint32_t count : {1u, 7u, 4096u, 24000u, 1000003u, 1u << 24}) {
      Sampler rng(91, 0, count, 0);
      expectBlockEqualsOneByOne(UniformIndex(count), rng, count);
    }
  });
}

TEST(Simd, StrataEqualScalar) {
  // The kernel behind candidates.stratify: every target's numbers are stratumOf's, bit for bit,
  // over runs of every length up to 70 and strata up to candidates.count's 4096.
  forEachSimdTarget([&](const std::string& t) {
    Sampler rng(103, 0, 0, 0);
    for (uint32_t n : {1u, 3u, 7u, 32u, 4096u})
      for (int count = 1; count <= 70; ++count) {
        float u[70], out[70];
        for (float& v : u) v = rng.next();
        const uint32_t k0 = rng.nextIndex(n);
        const int len = std::min<int>(count, int(n - k0));
        if (!simd::strata(u, k0, 1.0 / double(n), len, out)) {
          ASSERT_EQ(t, "scalar");
          continue;
        }
        for (int j = 0; j < len; ++j)
          ASSERT_EQ(out[j], stratumOf(u[j], k0 + uint32_t(j), 1.0 / double(n))) << t << " n " << n << " j " << j;
      }
  });
}

TEST(Simd, AliasIndicesEqualScalar) {
  // The kernel behind AliasTable::sampleBlock, with weights over 6 decades and some zero, at
  // sizes up to a million.
  forEachSimdTarget([&](const std::string&) {
    for (uint32_t count : {1u, 7u, 4096u, 24000u, 1000003u}) {
      Sampler rng(97, 0, count, 0);
      std::vector<double> w(count);
      for (double& x : w) x = rng.next() < 0.05f ? 0.0 : std::pow(10.0, 6.0 * rng.next());
      w[0] = 1.0;
      expectBlockEqualsOneByOne(AliasTable(w), rng, count);
    }
  });
}

TEST(Simd, ImagesEqualScalarOnEveryTarget) {
  // Whole estimators, whose candidates, temporal reuse (the camera moves) and spatial reuse run
  // the kernels: every target's image equals the scalar code's, bit for bit.
  Scene s = loadBuiltin("city", {{"emitters", "1500"}}, 40, 24);
  RayTracer tracer(s);
  const EmitterSet emitters(s);
  const std::vector<std::pair<std::string, std::vector<std::string>>> runs = {
      {"ris", {}},
      {"restir", {}},
      {"restir", {"reuse.weights=pairwise"}},
      {"restir-bvh", {}},
      {"restir-bvh", {"bvh.mode=defensive", "reuse.weights=unbiased"}},
      {"restir-bvh", {"bvh.mode=defensive", "candidates.bsdf=2", "reuse.weights=pairwise"}},
      {"restir-bvh", {"bvh.mode=defensive", "candidates.bsdf=2", "reuse.weights=pairwise", "reuse.temporal=false"}},
      // The norm as the target (target.channels).
      {"restir", {"reuse.weights=pairwise", "target.channels=norm"}},
      {"restir-bvh", {"bvh.mode=adaptive", "candidates.bsdf=2", "reuse.weights=pairwise", "target.channels=norm"}},
  };
  for (const auto& run : runs) {
    const std::string& method = run.first;  // not a structured binding: lambdas below capture it
    RenderSpec spec;
    spec.frames = 3;
    spec.sets = run.second;
    spec.orbitDegPerFrame = 1.5f;
    simd::pin("scalar");
    const std::vector<Vec3> reference = renderWith(s, tracer, emitters, method, spec).mean.pixels;
    forEachSimdTarget([&](const std::string& t) {
      if (t == "scalar") return;
      Rendered r = renderWith(s, tracer, emitters, method, spec);
      ASSERT_EQ(r.mean.pixels.size(), reference.size());
      for (size_t i = 0; i < reference.size(); ++i)
        for (int c = 0; c < 3; ++c)
          ASSERT_TRUE(sameBits(r.mean.pixels[i][c], reference[i][c])) << method << " pixel " << i;
    });
  }
}
