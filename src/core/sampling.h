// Sampling routines. Each takes explicit uniform numbers in [0,1) and states the measure of
// the density it returns, so that tests can compare frequencies with densities.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/large_array.h"
#include "core/math.h"
#include "core/rng.h"

namespace restir {

/// Uniform point on a triangle: returns barycentrics (b1, b2) of vertices 1 and 2
/// (b0 = 1 - b1 - b2). Density in area measure is 1 / area (Turk's square-root mapping).
inline Vec2 sampleTriangleUniform(float u1, float u2) {
  float su = std::sqrt(u1);
  return {su * (1.0f - u2), su * u2};
}

/// Cosine-weighted direction in the local frame (z = normal).
/// Density in solid angle: cos(theta) / pi.
inline Vec3 sampleCosineHemisphere(float u1, float u2) {
  float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
  return {r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0f, 1.0f - u1))};
}
inline float cosineHemispherePdf(float cosTheta) { return cosTheta > 0 ? cosTheta * kInvPi : 0.0f; }

/// Uniform point in the unit disc (polar mapping): density 1/pi per unit area.
inline Vec2 sampleDiscUniform(float u1, float u2) {
  float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
  return {r * std::cos(phi), r * std::sin(phi)};
}

/// k points uniform in the unit disc (density 1/pi per unit area) by rejection from the square
/// [-1, 1)^2, one next2() dimension per try, the accepted tries in order. The one sampler that
/// takes the stream, because rejection uses a variable number of dimensions. Hashes 16 tries
/// at a time and leaves the stream just after the k-th accepted try: the same points and the
/// same stream position as one next2() call per try, without a branch on each outcome.
inline void sampleDiscRejection(Sampler& rng, int k, Vec2* d) {
  constexpr int kTries = 16;
  int got = 0;
  while (got < k) {
    uint64_t h[kTries];
    float x[kTries], y[kTries];
    uint32_t accepted = 0;
    const uint32_t d0 = rng.dimension();
    rng.nextHashes(h, kTries);
    for (int j = 0; j < kTries; ++j) {
      x[j] = 2 * Sampler::first(h[j]) - 1, y[j] = 2 * Sampler::second(h[j]) - 1;
      accepted |= uint32_t(!(x[j] * x[j] + y[j] * y[j] > 1)) << j;
    }
    int last = 0;
    for (; accepted != 0 && got < k; accepted &= accepted - 1) {
      last = __builtin_ctz(accepted);
      d[got++] = {x[last], y[last]};
    }
    rng.seek(got == k ? d0 + uint32_t(last) + 1 : d0 + kTries);
  }
}

/// Streams that sampleDiscRejectionLanes runs side by side.
constexpr int kDiscLanes = 16;

/// sampleDiscRejection for the streams of lanes < kDiscLanes pixels at once, k <= 64: lane l
/// draws from the stream (key[l], from dimension dim[l] on) its points i < k to (dx[i][l],
/// dy[i][l]), and dim[l] goes on as the stream does. The same points and dimensions as
/// sampleDiscRejection; the SIMD kernel (simd::discLanes) runs the tries of every lane at once.
void sampleDiscRejectionLanes(const uint64_t* key, uint32_t* dim, int lanes, int k, float (*dx)[kDiscLanes],
                              float (*dy)[kDiscLanes]);

/// The sampler's uniform numbers are k / 2^24, k < 2^24 (Sampler::first): k of u.
constexpr uint32_t kUnitBits = 24;
constexpr uint64_t kUnits = uint64_t(1) << kUnitBits;  // 2^24, how many numbers there are
inline uint32_t unitsOf(float u) { return std::min(uint32_t(u * 0x1p24f), uint32_t(kUnits - 1)); }

/// Index min(floor(u n), n - 1) < n of a uniform number u = k / 2^24, n <= 2^24 (exact in doubles).
inline uint32_t uniformIndexOf(float u, uint32_t n) { return std::min(uint32_t(double(u) * double(n)), n - 1); }

/// Index i < n of one uniform number u = k / 2^24, n <= 2^24, with its exact pmf: i =
/// floor(u n) (exact in doubles: 24 by 24 significant bits), so index i takes the k in
/// [ceil(i 2^24 / n), ceil((i + 1) 2^24 / n)): q or q + 1 of them (2^24 = q n + r, r indices
/// with q + 1). pmf(i) is that count over 2^24: 1/n where n divides 2^24, otherwise within 1/q
/// of it relatively (0.14% at 24,000 emitters, 6% at a million), and estimators that divide by
/// the pmf returned stay unbiased at any n.
class ListIndex {
 public:
  ListIndex() = default;
  explicit ListIndex(uint32_t n);
  uint32_t size() const { return n_; }
  uint32_t sample(float u) const { return uniformIndexOf(u, n_); }
  /// Index i takes q + 1 numbers where a multiple of n lies in [i r, (i + 1) r), that is where
  /// (i (n - r)) mod n < r: by arithmetic, for a length known only where it is drawn (a list
  /// made at a shading point; construction costs one division).
  bool wide(uint32_t i) const { return (uint64_t(i) * s_) % n_ < r_; }
  float pmf(uint32_t i) const { return wide(i) ? pWide_ : pNarrow_; }
  /// What the SIMD kernel (simd::drawFromList) takes: n, r, n - r (mod n) and the two pmfs.
  uint32_t r() const { return r_; }
  uint32_t s() const { return s_; }
  float pWide() const { return pWide_; }
  float pNarrow() const { return pNarrow_; }

 private:
  uint32_t n_ = 0, r_ = 0, s_ = 0;
  float pWide_ = 0, pNarrow_ = 0;
};

/// ListIndex for a fixed n (the emitters), with the widths in a table made once (a bit per
/// index), which the SIMD draw gathers.
class UniformIndex {
 public:
  UniformIndex() = default;
  explicit UniformIndex(uint32_t n);
  uint32_t sample(float u) const { return widths_.sample(u); }
  float pmf(uint32_t i) const { return (wide_[i >> 5] >> (i & 31)) & 1 ? widths_.pWide() : widths_.pNarrow(); }
  /// sample() and pmf() of u[0..n): index[j], pmf[j] (the SIMD kernel simd::uniformIndices, the
  /// same values).
  void sampleBlock(const float* u, int n, uint32_t* index, float* pmf) const;
  /// pmf() of index[0..n) (indices below the count): pmf[j] (the SIMD kernel simd::uniformPmfs).
  void pmfBlock(const uint32_t* index, int n, float* pmf) const;

 private:
  ListIndex widths_;
  std::vector<uint32_t> wide_;  // bit i: widths_.wide(i)
};

/// Walker's alias table over non-negative weights (Vose's construction). sample(u) takes bin
/// i = floor(k n / 2^24) of u = k / 2^24 and keeps it where the rest of k n (mod 2^24) is below
/// the bin's threshold, else its alias: all in integers, so pmf(i) is the exact probability of
/// i under the 2^24 equally likely u (counted at construction), w_i / sum(w) to within about
/// n / 2^24 of it. An index of positive weight keeps a positive pmf (n <= 2^24).
class AliasTable {
 public:
  AliasTable() = default;
  explicit AliasTable(const std::vector<double>& weights);
  uint32_t sample(float u) const {
    const uint64_t m = uint64_t(unitsOf(u)) * bins_.size();
    const uint32_t i = uint32_t(m >> kUnitBits), rest = uint32_t(m & (kUnits - 1));
    return rest < bins_[i].keep ? i : bins_[i].alias;
  }
  float pmf(uint32_t i) const { return pmf_[i]; }
  /// sample() and pmf() of u[0..n): index[j], pmf[j] (the SIMD kernel simd::aliasIndices, the
  /// same values).
  void sampleBlock(const float* u, int n, uint32_t* index, float* pmf) const;
  size_t size() const { return pmf_.size(); }
  bool empty() const { return pmf_.empty(); }

 private:
  struct Bin {
    uint32_t keep;   // the bin's own index where the rest is below this (2^24: always)
    uint32_t alias;  // index taken otherwise
  };
  LargeArray<Bin> bins_;  // on huge pages (large_array.h): drawn at random
  LargeArray<float> pmf_;
};

}  // namespace restir
