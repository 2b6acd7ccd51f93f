// Each sampling routine against its density (chi-square, Šidák-corrected over the file).
#include <gtest/gtest.h>

#include <cmath>

#include "core/rng.h"
#include "core/sampling.h"
#include "lights/emitters.h"
#include "scene/mesh_builder.h"
#include "simd_targets.h"
#include "stats.h"

using namespace restir;
using namespace restir::test;

namespace {
constexpr double kAlpha = 1e-3;
constexpr int kTestsInFile = 6;
const double kLevel = sidak(kAlpha, kTestsInFile);
}  // namespace

TEST(Sampling, TriangleAreaUniform) {
  // Barycentric grid: cells fully inside the triangle have probability 2/N^2, cells on the
  // diagonal b1 + b2 = 1 are cut in half (1/N^2), the rest 0.
  const int N = 20;
  const int n = 400000;
  std::vector<double> obs(N * N, 0), prob(N * N, 0);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j)
      prob[i * N + j] = (i + j + 2 <= N) ? 2.0 / (N * N) : (i + j + 1 == N ? 1.0 / (N * N) : 0.0);
  for (int k = 0; k < n; ++k) {
    Sampler rng(7, 0, uint64_t(k), 0);
    float u1 = rng.next(), u2 = rng.next();
    Vec2 b = sampleTriangleUniform(u1, u2);
    ASSERT_GE(b.x, 0);
    ASSERT_GE(b.y, 0);
    ASSERT_LE(b.x + b.y, 1.0f + 1e-6f);
    int i = std::min(N - 1, int(b.x * N)), j = std::min(N - 1, int(b.y * N));
    obs[i * N + j] += 1;
  }
  EXPECT_GT(chiSquarePValue(obs, prob, n), kLevel);
}

TEST(Sampling, CosineHemisphere) {
  // Bins in (theta, phi): P = (phi1 - phi0) / pi * (sin^2 theta1 - sin^2 theta0) / 2.
  const int T = 16, P = 32, n = 400000;
  std::vector<double> obs(T * P, 0), prob(T * P, 0);
  for (int i = 0; i < T; ++i)
    for (int j = 0; j < P; ++j) {
      double t0 = 0.5 * M_PI * i / T, t1 = 0.5 * M_PI * (i + 1) / T;
      prob[i * P + j] = (2 * M_PI / P) / M_PI * (std::sin(t1) * std::sin(t1) - std::sin(t0) * std::sin(t0)) / 2;
    }
  for (int k = 0; k < n; ++k) {
    Sampler rng(11, 0, uint64_t(k), 0);
    float u1 = rng.next(), u2 = rng.next();
    Vec3 d = sampleCosineHemisphere(u1, u2);
    ASSERT_NEAR(length(d), 1.0f, 1e-5f);
    ASSERT_GE(d.z, 0.0f);
    double theta = std::acos(std::min(1.0f, d.z)), phi = std::atan2(d.y, d.x);
    if (phi < 0) phi += 2 * M_PI;
    int i = std::min(T - 1, int(theta / (0.5 * M_PI) * T)), j = std::min(P - 1, int(phi / (2 * M_PI) * P));
    obs[i * P + j] += 1;
  }
  EXPECT_GT(chiSquarePValue(obs, prob, n), kLevel);
  EXPECT_NEAR(cosineHemispherePdf(0.5f), 0.5f / kPi, 1e-7f);
  EXPECT_EQ(cosineHemispherePdf(-0.1f), 0.0f);
}

TEST(Sampling, DiscOffsetsUniform) {
  // Bins of equal area: R rings (r^2 uniform) times P sectors, each of probability 1 / (R P).
  // Each of a pixel's k points separately (independent over the pixels), and the table itself.
  const int R = 8, P = 16, k = 8, draws = 50000;
  auto bin = [&](Vec2 p) {
    const double r2 = double(p.x) * p.x + double(p.y) * p.y;
    double phi = std::atan2(p.y, p.x);
    if (phi < 0) phi += 2 * M_PI;
    return std::min(R - 1, int(r2 * R)) * P + std::min(P - 1, int(phi / (2 * M_PI) * P));
  };
  const std::vector<double> prob(R * P, 1.0 / (R * P));
  std::vector<std::vector<double>> obs(k, std::vector<double>(R * P, 0));
  Vec2 d[k];
  for (int s = 0; s < draws; ++s) {
    Sampler rng(13, 0, uint64_t(s), 0);
    sampleDiscOffsets(rng, k, d);
    ASSERT_EQ(rng.dimension(), 1u);  // one dimension a pixel
    for (int i = 0; i < k; ++i) {
      ASSERT_LE(double(d[i].x) * d[i].x + double(d[i].y) * d[i].y, 1.0);
      obs[i][bin(d[i])] += 1;
    }
    for (int i = 1; i < k; ++i) ASSERT_FALSE(d[i].x == d[0].x && d[i].y == d[0].y) << "a point twice";
  }
  for (int i = 0; i < k; ++i) EXPECT_GT(chiSquarePValue(obs[i], prob, double(draws)), kLevel) << "point " << i;
  // The table alone: a low-discrepancy set, so every bin within a few points of its share.
  std::vector<double> table(R * P, 0);
  for (uint32_t j = 0; j < kDiscTableSize; ++j) table[bin({discTable()[2 * j], discTable()[2 * j + 1]})] += 1;
  for (double c : table) EXPECT_NEAR(c, double(kDiscTableSize) / (R * P), 8.0);
}

TEST(Sampling, AliasTableMatchesWeights) {
  std::vector<double> w = {0.0, 1.0, 5.0, 0.5, 3.0, 0.0, 10.0, 0.25};
  for (int i = 0; i < 60; ++i) w.push_back(double((i * 37) % 11));
  AliasTable table(w);
  double sum = 0;
  for (double x : w) sum += x;
  std::vector<double> obs(w.size(), 0), prob(w.size());
  for (size_t i = 0; i < w.size(); ++i) {
    prob[i] = w[i] / sum;
    EXPECT_NEAR(table.pmf(uint32_t(i)), prob[i], 1e-6);
  }
  const int n = 500000;
  for (int k = 0; k < n; ++k) {
    Sampler rng(3, 0, uint64_t(k), 0);
    obs[table.sample(rng.next())] += 1;
  }
  EXPECT_GT(chiSquarePValue(obs, prob, n), kLevel);
  EXPECT_THROW(AliasTable(std::vector<double>{0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(AliasTable(std::vector<double>{1.0, -1.0}), std::invalid_argument);
}

// Every one of the 2^24 uniform numbers k / 2^24 the sampler makes, through the index maps: each
// index's count is its pmf times 2^24 exactly, at sizes where 1/N and w_i / sum(w) are off by
// up to N / 2^24 (5% at a million: the pmfs claimed before were those, and biased estimators
// that divide by them).
TEST(Sampling, IndexPmfsAreExactOverEveryUniformNumber) {
  constexpr uint32_t S = 1u << 24;
  auto check = [&](uint32_t n, auto&& sample, auto&& pmf, const std::vector<double>* weights) {
    std::vector<uint32_t> count(n, 0);
    for (uint32_t k = 0; k < S; ++k) ++count[sample(float(k) * 0x1p-24f)];
    double sum = 0;
    for (uint32_t i = 0; i < n; ++i) {
      ASSERT_EQ(double(pmf(i)) * double(S), double(count[i])) << "n " << n << " index " << i;
      sum += double(pmf(i));
      if (weights) {
        ASSERT_EQ((*weights)[i] > 0, count[i] > 0) << "index " << i;
      }
    }
    EXPECT_EQ(sum, 1.0);
  };
  for (uint32_t n : {1u, 7u, 24000u, 1u << 20, 1000003u}) {
    const UniformIndex u(n);
    check(
        n, [&](float x) { return u.sample(x); }, [&](uint32_t i) { return u.pmf(i); }, nullptr);
  }
  for (uint32_t n : {1u, 3u, 7u, 4096u, 24000u, 1000003u, (1u << 24) - 1}) {
    const ListIndex list(n);
    check(
        n, [&](float x) { return list.sample(x); }, [&](uint32_t i) { return list.pmf(i); }, nullptr);
    // pmfs() visits every index with pmf(i), in order.
    uint32_t next = 0;
    list.pmfs([&](uint32_t i, float p) {
      ASSERT_EQ(i, next++);
      ASSERT_EQ(p, list.pmf(i)) << "n " << n << " index " << i;
    });
    EXPECT_EQ(next, n);
  }
  for (uint32_t n : {5u, 24000u, 300007u}) {
    // Weights over 6 decades, some zero.
    Sampler rng(77, 0, n, 0);
    std::vector<double> w(n);
    for (double& x : w) x = rng.next() < 0.05f ? 0.0 : std::pow(10.0, 6.0 * rng.next());
    w[0] = 1.0;
    const AliasTable table(w);
    check(
        n, [&](float x) { return table.sample(x); }, [&](uint32_t i) { return table.pmf(i); }, &w);
  }
}

// Stratified candidates (candidates.stratify): stratum k of n of every 24-bit number, over
// k = 0 .. n-1, gives every 24-bit number exactly n times (the strata's mixture is the uniform
// numbers' distribution, so a technique's pmf stays exact), each in its stratum [k/n, (k+1)/n)
// floored to the 24-bit grid; at the largest n (candidates.count's 4096) the floor matches
// integer division.
TEST(Sampling, StrataMixToEveryUniformNumberExactly) {
  constexpr uint32_t S = 1u << 24;
  for (uint32_t n : {1u, 3u, 7u}) {
    std::vector<uint8_t> count(S, 0);
    const double inv = 1.0 / double(n);
    for (uint32_t k = 0; k < n; ++k)
      for (uint32_t m = 0; m < S; ++m) {
        const float v = stratumOf(float(m) * 0x1p-24f, k, inv);
        const uint32_t r = uint32_t(v * 0x1p24f);
        ASSERT_EQ(float(r) * 0x1p-24f, v);
        ASSERT_TRUE(r >= uint64_t(k) * S / n && r <= (uint64_t(k + 1) * S - 1) / n) << n << " " << k;
        ++count[r];
      }
    for (uint32_t m = 0; m < S; ++m) ASSERT_EQ(count[m], n) << "n " << n << " number " << m;
  }
  for (uint32_t n : {4095u, 4096u}) {
    const double inv = 1.0 / double(n);
    for (uint32_t k = 0; k < n; k += 13)
      for (uint32_t m = 0; m < S; m += 4099) {
        const uint64_t exact = (uint64_t(k) * S + m) / n;
        ASSERT_EQ(stratumOf(float(m) * 0x1p-24f, k, inv), float(exact) * 0x1p-24f) << n << " " << k << " " << m;
      }
    ASSERT_EQ(stratumOf(float(S - 1) * 0x1p-24f, n - 1, inv), float(S - 1) * 0x1p-24f);
  }
}

namespace {
Scene emitterScene() {
  Scene s;
  for (int i = 0; i < 40; ++i) {
    float size = 0.1f + 0.05f * float(i % 7);
    Vec3 Le(1.0f + float(i % 5), 0.5f * float(i % 3), 2.0f);
    uint32_t m = addMaterial(s, std::string("e").append(std::to_string(i)), Vec3(0.5f), Le, i % 4 == 0);
    addTriangle(s, {float(i), 0, 0}, {float(i) + size, 0, 0}, {float(i), size, 0}, m);
  }
  return s;
}

void checkSelector(EmitterSelector::Kind kind, uint64_t seed) {
  Scene s = emitterScene();
  EmitterSet set(s);
  ASSERT_EQ(set.size(), 40u);
  EmitterSelector sel(set, kind);
  double total = 0;
  for (const Emitter& e : set.emitters) total += e.power();
  std::vector<double> obs(set.size(), 0), prob(set.size());
  double pmfSum = 0;
  for (uint32_t i = 0; i < set.size(); ++i) {
    prob[i] = kind == EmitterSelector::Kind::Uniform ? 1.0 / double(set.size()) : set.emitters[i].power() / total;
    EXPECT_NEAR(sel.pmf(i), prob[i], 1e-6);
    pmfSum += sel.pmf(i);
  }
  EXPECT_NEAR(pmfSum, 1.0, 1e-5);
  const int n = 400000;
  for (int k = 0; k < n; ++k) {
    Sampler rng(seed, 0, uint64_t(k), 0);
    obs[sel.sample(rng.next())] += 1;
  }
  EXPECT_GT(chiSquarePValue(obs, prob, n), kLevel);
  // The block form draws the same emitters with the same pmfs.
  float u[64], pmf[64];
  uint32_t e[64];
  Sampler rng(seed, 1, 0, 0);
  for (float& x : u) x = rng.next();
  sel.sampleBlock(u, 64, e, pmf);
  for (int j = 0; j < 64; ++j) {
    ASSERT_EQ(e[j], sel.sample(u[j]));
    ASSERT_EQ(pmf[j], sel.pmf(e[j]));
  }
}
}  // namespace

TEST(Sampling, UniformEmitterPmf) { checkSelector(EmitterSelector::Kind::Uniform, 5); }
TEST(Sampling, PowerEmitterPmf) { checkSelector(EmitterSelector::Kind::Power, 6); }

TEST(Sampling, ZeroAreaEmittersAreSkipped) {
  Scene s = emitterScene();
  uint32_t m = addMaterial(s, "degenerate", Vec3(0.5f), Vec3(1.0f));
  addTriangle(s, {0, 0, 0}, {1, 0, 0}, {2, 0, 0}, m);
  EmitterSet set(s);
  EXPECT_EQ(set.size(), 40u);
  EXPECT_EQ(set.skippedZeroArea, 1u);
}

TEST(Rng, DeterministicAndDistinctStreams) {
  Sampler a(1, 2, 3, 4), b(1, 2, 3, 4), c(1, 2, 3, 5), d(2, 2, 3, 4);
  for (int i = 0; i < 8; ++i) {
    float x = a.next();
    EXPECT_EQ(x, b.next());
    EXPECT_NE(x, c.next());
    EXPECT_NE(x, d.next());
  }
}

TEST(Rng, HashBlockEqualsNext2) {
  for (int n : {1, 7, 64}) {
    Sampler a(5, 6, 7, 8, 3), b(5, 6, 7, 8, 3);
    uint64_t h[64];
    b.nextHashes(h, n);
    for (int i = 0; i < n; ++i) {
      Vec2 x = a.next2(), y = Sampler::pair(h[i]);
      ASSERT_EQ(x.x, y.x);
      ASSERT_EQ(x.y, y.y);
    }
    EXPECT_EQ(a.dimension(), b.dimension());
    EXPECT_EQ(a.next(), b.next());
  }
  // first() of a hash is what next() returns for that dimension.
  Sampler a(9, 1, 2, 3), b(9, 1, 2, 3);
  uint64_t h[16];
  b.nextHashes(h, 16);
  for (int i = 0; i < 16; ++i) ASSERT_EQ(a.next(), Sampler::first(h[i]));
}

TEST(Rng, DiscLanesEqualSampleDiscOffsets) {
  // sampleDiscOffsetsLanes against sampleDiscOffsets lane by lane: every lane count, streams
  // starting at different dimensions, k up to 64. The same points bit for bit, the same
  // dimensions after, and rows past k and lanes past `lanes` untouched.
  Sampler pick(11, 0, 0, 0);
  for (int k : {1, 2, 8, 13, 33, 64}) {
    for (int lanes = 1; lanes <= kDiscLanes; ++lanes) {
      uint64_t key[kDiscLanes];
      uint32_t dim[kDiscLanes], dim0[kDiscLanes];
      for (int l = 0; l < kDiscLanes; ++l)
        key[l] = Sampler::keyOf(FrameKey(5, uint32_t(k)), uint64_t(lanes * 100 + l), 3),
        dim[l] = dim0[l] = pick.nextIndex(40);
      float dx[64][kDiscLanes], dy[64][kDiscLanes];
      for (int i = 0; i < 64; ++i)
        for (int l = 0; l < kDiscLanes; ++l) dx[i][l] = dy[i][l] = -7.0f;
      sampleDiscOffsetsLanes(key, dim, lanes, k, dx, dy);
      for (int l = 0; l < kDiscLanes; ++l) {
        if (l >= lanes) {
          ASSERT_EQ(dim[l], dim0[l]);
          for (int i = 0; i < 64; ++i) ASSERT_EQ(dx[i][l], -7.0f);
          continue;
        }
        Sampler rng = Sampler::resume(key[l], dim0[l]);
        Vec2 d[64];
        sampleDiscOffsets(rng, k, d);
        for (int i = 0; i < k; ++i) {
          ASSERT_EQ(d[i].x, dx[i][l]) << "k " << k << " lanes " << lanes << " lane " << l << " point " << i;
          ASSERT_EQ(d[i].y, dy[i][l]);
        }
        for (int i = k; i < 64; ++i) ASSERT_EQ(dx[i][l], -7.0f);
        ASSERT_EQ(rng.dimension(), dim[l]) << "k " << k << " lanes " << lanes << " lane " << l;
      }
    }
  }
  // A fresh Sampler and resume(keyOf(...), 0) are the same stream.
  Sampler a(FrameKey(2, 3), 4, 5), b = Sampler::resume(Sampler::keyOf(FrameKey(2, 3), 4, 5), 0);
  for (int i = 0; i < 8; ++i) ASSERT_EQ(a.next(), b.next());
}

TEST(Grid, CellsByMultiplyEqualDivision) {
  // GridCells against gridCell's division: random coordinates, and coordinates on and next to
  // cell boundaries (k side, one float step either way), where the product and the quotient
  // may round to opposite sides; sides of every scale, NaN and infinities.
  Sampler rng(47, 0, 0, 0);
  const double sides[] = {1.0, 0.1, 0.37, 1e-6, 3.3e-3, 12.5, 0.2500001, double(0.3f), 1e3};
  for (double side : sides) {
    const GridCells cells(side);
    for (int t = 0; t < 200000; ++t) {
      float v;
      if (t % 2 == 0) {
        v = float((rng.next() * 2.0f - 1.0f) * 1e4f * float(side));
      } else {
        const double k = std::floor((rng.next() * 2.0f - 1.0f) * 5000.0f);
        v = float(k * side);
        const int step = int(rng.nextIndex(5)) - 2;
        for (int s = 0; s < std::abs(step); ++s) v = std::nextafter(v, step > 0 ? INFINITY : -INFINITY);
      }
      ASSERT_EQ(cells(v), gridCell(v, side)) << "side " << side << " v " << v;
    }
    for (float v : {0.0f, -0.0f, NAN, INFINITY, -INFINITY, 3e38f, -3e38f, 1e-30f, -1e-30f})
      ASSERT_EQ(cells(v), gridCell(v, side)) << "side " << side << " v " << v;
  }
}
