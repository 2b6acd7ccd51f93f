// The unbiasedness harness every estimator claimed unbiased goes through: many independent
// seeded renders against a converged reference of the same camera, per-pixel t-tests with a
// family-wise level (Sidak), and a t-test of the image mean; biased configurations have their
// bias measured and printed. Also the chi-square check of a candidate source's pmf.
#pragma once
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/rng.h"
#include "lights/candidate_source.h"
#include "render_helpers.h"
#include "scene/scene.h"
#include "stats.h"

namespace restir::test {

/// Family-wise significance level of the statistical tests.
constexpr double kAlpha = 1e-3;

/// A built-in scene with its `scene.*` keys, at w x h pixels.
inline Scene loadBuiltin(const std::string& name, std::vector<std::pair<std::string, std::string>> keys, int w, int h) {
  Params p;
  for (auto& [k, v] : keys) p.set(k, v);
  Scene s = loadScene(name, p);
  s.camera.width = w;
  s.camera.height = h;
  return s;
}

struct UnbiasedCase {
  std::string method;
  std::vector<std::string> sets;
  bool claimedUnbiased;
};

/// Under the sanitizers (scripts/reliability.sh sets RESTIR_TEST_RUNS_SCALE to a scale in
/// (0, 1)) testAgainstReference makes `runs` and its reference's samples times the scale (at
/// least 16 runs and 64 samples) and tests no statistics: memory and undefined-behaviour errors
/// need the code paths, and fewer runs break the t-tests' normal approximation (heavy-tailed
/// pixels). The normal test run tests them.
inline double runsScale() {
  const char* s = std::getenv("RESTIR_TEST_RUNS_SCALE");
  const double f = s ? std::atof(s) : 1.0;
  return f > 0 && f < 1 ? f : 1.0;
}
inline bool statisticsTested() { return runsScale() == 1.0; }
inline int scaledRuns(int runs) {
  return statisticsTested() ? runs : std::max(std::min(runs, 16), int(runs * runsScale()));
}

/// Runs `runs` independent renders (seeds 1..runs; scaledRuns(runs) of them) of `frames` frames
/// each and tests the per-pixel mean against a reference of the same camera. An animated scene
/// moves at `fps` frames per second (from time 0), and the last frame's image is tested against
/// the reference of the last frame's pose (a static copy of it). Returns the relative bias of the
/// image mean, and its t statistic in *imageT where given.
inline double testAgainstReference(const Scene& scene, const UnbiasedCase& c, int runs, uint32_t frames,
                                   uint32_t refSpp, float orbit = 0, double fps = 30, double* imageT = nullptr) {
  // Whether this call asserts its statistics (a claim, and not a sanitizer run).
  const bool asserted = c.claimedUnbiased && statisticsTested();
  runs = scaledRuns(runs);
  if (!statisticsTested()) refSpp = std::max(64u, uint32_t(refSpp * runsScale()));
  // `target.channels` belongs to the emitters (a session reads it there).
  const TargetChannels target = targetOfSets(c.sets);
  RayTracer tracer(scene);
  EmitterSet emitters(scene);
  emitters.target = target;
  Scene last = scene;
  last.camera = orbitCamera(scene.camera, orbit, frames - 1);
  if (scene.animated()) {
    poseScene(last, float(double(frames - 1) / fps));
    last.animations.clear();  // the pose, as plain triangles
  }
  RenderSpec refSpec;
  refSpec.spp = refSpp;
  refSpec.seed = 1000003;
  // Pixel centres: the light-transport estimators are compared, not the pixel-filter noise of
  // tiny directly seen emitters (rare, heavy-tailed events a t-test cannot handle).
  refSpec.jitter = false;
  RayTracer lastTracer(last);
  EmitterSet lastEmitters(last);
  Rendered ref = renderWith(last, lastTracer, lastEmitters, "reference", refSpec);
  const size_t n = ref.mean.pixels.size();
  std::vector<double> sum(3 * n, 0), sumSq(3 * n, 0), nonZero(3 * n, 0);
  for (int r = 0; r < runs; ++r) {
    RenderSpec spec;
    spec.frames = frames;
    spec.seed = uint64_t(r + 1);
    spec.sets = c.sets;
    spec.orbitDegPerFrame = orbit;
    spec.lastFrameOnly = orbit != 0 || scene.animated();
    spec.jitter = false;
    Rendered img;
    if (scene.animated()) {  // each run moves its own copy
      Scene moving = scene;
      RayTracer movingTracer(moving);
      EmitterSet movingEmitters(moving);
      movingEmitters.target = target;
      SceneMotion motion(moving, movingTracer, movingEmitters, fps, 0.0);
      spec.motion = &motion;
      img = renderWith(moving, movingTracer, movingEmitters, c.method, spec);
    } else {
      img = renderWith(scene, tracer, emitters, c.method, spec);
    }
    for (size_t i = 0; i < n; ++i)
      for (int ch = 0; ch < 3; ++ch) {
        double v = img.mean.pixels[i][ch];
        EXPECT_TRUE(std::isfinite(v));
        sum[3 * i + ch] += v;
        sumSq[3 * i + ch] += v * v;
        nonZero[3 * i + ch] += v != 0 ? 1 : 0;
      }
  }
  const int m = int(3 * n);
  const double tMax = tThreshold(kAlpha, m, runs - 1);
  double sumMean = 0, sumRef = 0, varSum = 0, maxT = 0;
  int failures = 0, sparse = 0;
  for (size_t k = 0; k < 3 * n; ++k) {
    double mean = sum[k] / runs;
    double refV = ref.mean.pixels[k / 3][int(k % 3)], refVar = ref.varianceOfMean.pixels[k / 3][int(k % 3)];
    // The runs' sample variance misses rare events (a sliver of light past an occluder, seen in
    // under 1% of samples) when none occurred in these runs; floor it with the reference
    // estimator's per-sample variance at the same number of samples, which has seen them.
    double var = std::max(std::max(0.0, (sumSq[k] - runs * mean * mean) / (runs - 1)) / runs,
                          refVar * double(refSpp) / (double(runs) * frames));
    sumMean += mean;
    sumRef += refV;
    varSum += var + refVar;
    if (var + refVar <= 0) {
      if (asserted) {
        EXPECT_NEAR(mean, refV, 1e-6 * (1 + std::fabs(refV))) << c.method << " pixel " << k / 3;
      }
      continue;
    }
    // A pixel lit by a rare event (e.g. a sliver of light seen past an occluder) gives a
    // run distribution far from normal: with fewer than 10 non-zero runs the t-test does not
    // apply. Such pixels still count in the image-mean test below.
    if (nonZero[k] < 10) {
      ++sparse;
      continue;
    }
    double t = (mean - refV) / std::sqrt(var + refVar);
    if (std::fabs(t) > tMax && asserted)
      ADD_FAILURE() << c.method << " pixel " << k / 3 << " channel " << k % 3 << ": mean " << mean << " +- "
                    << std::sqrt(var) << ", reference " << refV << " +- " << std::sqrt(refVar) << " (t = " << t << ")";
    maxT = std::max(maxT, std::fabs(t));
    failures += std::fabs(t) > tMax ? 1 : 0;
  }
  double relBias = (sumMean - sumRef) / sumRef;
  double tImage = (sumMean - sumRef) / std::sqrt(varSum);
  if (imageT) *imageT = tImage;
  std::string label = c.method;
  for (const auto& s : c.sets) label += " " + s;
  std::printf("[bias] %-8s %-70s relative bias %+.4f%%  image t %+.2f  max |t| %.2f (threshold %.2f, %d sparse)\n",
              scene.name.c_str(), label.c_str(), 100 * relBias, tImage, maxT, tMax, sparse);
  if (asserted) {
    EXPECT_EQ(failures, 0) << label << ": " << failures << " pixel channels beyond |t| " << tMax << " (max " << maxT
                           << ")";
    EXPECT_LT(std::fabs(tImage), tThreshold(kAlpha, 1, runs - 1)) << label << ": image mean bias " << relBias;
  }
  return relBias;
}

/// The contract's promises of a candidate source at shading point x, with M candidates:
/// pmf() sums to 1 over the emitters, sampleBlock returns pmf()'s value for what it draws,
/// and the frequencies of `draws` candidates match pmf() (chi-square at level `level`). With
/// `onePerTrial`, each trial's M candidates are drawn and checked, but only candidate t mod M
/// of trial t counts: for a source whose candidates depend on each other (stratified ones),
/// the counted draws are then independent, each of the mixture pmf.
template <CandidateSource S>
void checkSourcePmf(const S& source, size_t emitters, const SurfacePoint& x, uint32_t M, int draws, double level,
                    uint64_t seed, bool onePerTrial = false) {
  typename S::Scratch scratch;
  const typename S::Local l = source.prepare(x, scratch);
  std::vector<double> prob(emitters), obs(emitters, 0.0);
  double total = 0;
  for (uint32_t e = 0; e < emitters; ++e) total += prob[e] = source.pmf(l, e, M);
  ASSERT_NEAR(total, 1.0, 1e-4) << "the pmf must sum to one";
  for (uint32_t e = 0; e < emitters; ++e)
    ASSERT_TRUE(!sourceSurelyReaches(source, x, e) || prob[e] > 0) << "surelyReaches() where the pmf is 0: " << e;
  std::vector<float> u(M);
  std::vector<uint32_t> e(M);
  std::vector<float> pmf(M);
  int n = 0;
  for (uint64_t t = 0; n < draws; ++t) {
    Sampler rng(seed, 0, t, 0);
    for (float& v : u) v = rng.next();
    for (uint32_t i0 = 0; i0 < M; i0 += 64) {
      const int nb = int(std::min<uint32_t>(64, M - i0));
      if constexpr (kDrawsWords<S>) {
        uint64_t words[64];
        for (int j = 0; j < nb; ++j) words[j] = Sampler::hash(rng.key(), 1000 + i0 + uint32_t(j));
        source.sampleBlockWords(l, i0, M, words, nb, &e[i0], &pmf[i0]);
      } else {
        source.sampleBlock(l, i0, M, &u[i0], nb, &e[i0], &pmf[i0]);
      }
    }
    for (uint32_t i = 0; i < M; ++i) {
      ASSERT_LT(e[i], emitters);
      ASSERT_FLOAT_EQ(pmf[i], float(prob[e[i]])) << "sampleBlock's pmf differs from pmf()";
      ASSERT_EQ(sourceReaches(source, l, e[i], M), prob[e[i]] > 0) << "reaches() differs from pmf() > 0";
      if (!onePerTrial) obs[e[i]] += 1;
    }
    if (onePerTrial) obs[e[t % M]] += 1;
    n += onePerTrial ? 1 : int(M);
  }
  EXPECT_GT(chiSquarePValue(obs, prob, n), level) << "frequencies do not match the pmf";
}

/// checkSourcePmf for a source with per-frame state (light tiles): each trial is a frame of its
/// own (beginFrame), whose candidate t mod M alone is counted, so that the trials are
/// independent and the candidate's marginal over frames and positions is the mixture pmf.
template <CandidateSource S>
void checkSourcePmfOverFrames(S& source, size_t emitters, const SurfacePoint& x, uint32_t M, int trials, double level,
                              uint64_t seed) {
  typename S::Scratch scratch;
  std::vector<double> prob(emitters), obs(emitters, 0.0);
  std::vector<float> u(M), pmf(M);
  std::vector<uint32_t> e(M);
  for (int t = 0; t < trials; ++t) {
    sourceBeginFrame(source, FrameKey(seed, uint32_t(t)));
    const typename S::Local l = source.prepare(x, scratch);
    if (t == 0) {
      double total = 0;
      for (uint32_t k = 0; k < emitters; ++k) total += prob[k] = source.pmf(l, k, M);
      ASSERT_NEAR(total, 1.0, 1e-4) << "the pmf must sum to one";
    }
    Sampler rng(seed, 0, uint64_t(t), 1);
    for (float& v : u) v = rng.next();
    for (uint32_t i0 = 0; i0 < M; i0 += 64)
      source.sampleBlock(l, i0, M, &u[i0], int(std::min<uint32_t>(64, M - i0)), &e[i0], &pmf[i0]);
    for (uint32_t i = 0; i < M; ++i) {
      ASSERT_LT(e[i], emitters);
      ASSERT_FLOAT_EQ(pmf[i], source.pmf(l, e[i], M)) << "sampleBlock's pmf differs from pmf()";
      ASSERT_FLOAT_EQ(pmf[i], float(prob[e[i]])) << "the pmf changed between frames";
    }
    obs[e[uint32_t(t) % M]] += 1;
  }
  EXPECT_GT(chiSquarePValue(obs, prob, trials), level) << "frequencies do not match the pmf";
}

}  // namespace restir::test
