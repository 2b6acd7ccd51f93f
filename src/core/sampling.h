// Sampling routines. Each takes explicit uniform numbers in [0,1) and states the measure of
// the density it returns, so that tests can compare frequencies with densities.
#pragma once
#include <algorithm>
#include <bit>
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

/// The spatial reuse's neighbour offsets (as RTXDI's neighbour offset buffer): kDiscTableSize
/// points of the unit disc, the R2 low-discrepancy sequence (Roberts 2018) in [-1, 1)^2 where it
/// falls inside the disc, so that consecutive entries spread over the disc: entry j at
/// (discTable()[2 j], discTable()[2 j + 1]). Made once, the same on every machine.
constexpr uint32_t kDiscTableSize = 8192;
const float* discTable();

/// The k <= kDiscTableSize points of one pixel from one 64-bit hash h of its stream: the table's
/// entries from a uniform start on (consecutive, mod its size), all under one of the square's 8
/// symmetries (swap x and y, negate x, negate y; 3 more bits of h). Each point is a uniform table
/// entry under a uniform symmetry, an even spread over the disc, and a pixel's k points are
/// spread like consecutive points of the sequence (no two alike). No rejection loop: one hash a
/// pixel, where rejection took about 1.3 k.
template <class Out>
inline void discOffsetsOf(uint64_t h, int k, Out&& out) {
  const float* table = discTable();
  // 13 bits of start, then the symmetry without branches: which coordinate comes first, and
  // the sign bits to flip. out(i, x, y) takes point i.
  const uint32_t start = uint32_t(h >> 51), swap = uint32_t(h >> 48) & 1u;
  const uint32_t flipX = (uint32_t(h >> 49) & 1u) << 31, flipY = (uint32_t(h >> 50) & 1u) << 31;
  for (int i = 0; i < k; ++i) {
    const float* p = table + 2 * ((start + uint32_t(i)) & (kDiscTableSize - 1));
    out(i, std::bit_cast<float>(std::bit_cast<uint32_t>(p[swap]) ^ flipX),
        std::bit_cast<float>(std::bit_cast<uint32_t>(p[swap ^ 1u]) ^ flipY));
  }
}

/// k <= kDiscTableSize disc points (discOffsetsOf) from the stream's next dimension.
inline void sampleDiscOffsets(Sampler& rng, int k, Vec2* d) {
  uint64_t h;
  rng.nextHashes(&h, 1);
  discOffsetsOf(h, k, [&](int i, float x, float y) { d[i] = {x, y}; });
}

/// Streams that sampleDiscOffsetsLanes runs side by side.
constexpr int kDiscLanes = 16;

/// sampleDiscOffsets for the streams of lanes <= kDiscLanes pixels at once, k <= 64: lane l
/// draws from the stream (key[l], dimension dim[l]) its points i < k to (dx[i][l], dy[i][l]),
/// and dim[l] goes on by one, as the stream does.
void sampleDiscOffsetsLanes(const uint64_t* key, uint32_t* dim, int lanes, int k, float (*dx)[kDiscLanes],
                            float (*dy)[kDiscLanes]);

/// The sampler's uniform numbers are k / 2^24, k < 2^24 (Sampler::first): k of u.
constexpr uint32_t kUnitBits = 24;
constexpr uint64_t kUnits = uint64_t(1) << kUnitBits;  // 2^24, how many numbers there are
inline uint32_t unitsOf(float u) { return std::min(uint32_t(u * 0x1p24f), uint32_t(kUnits - 1)); }

/// Index min(floor(u n), n - 1) < n of a uniform number u = k / 2^24, n <= 2^24 (exact in doubles).
inline uint32_t uniformIndexOf(float u, uint32_t n) { return std::min(uint32_t(double(u) * double(n)), n - 1); }

/// Stratum k < n of a 24-bit uniform number u = m / 2^24 (stratified candidates), from invN =
/// 1 / n: floor((k 2^24 + m) / n) / 2^24, in [k / n, (k + 1) / n) floored to the 2^-24 grid.
/// For k uniform over 0 .. n-1 and m over the 2^24 numbers, k 2^24 + m is uniform over n 2^24
/// integers, and each result comes from n of them: the mixture of the n strata is the 24-bit
/// uniform exactly, so n draws of one technique, draw k from stratum k, have the technique's
/// density as their mixture. The floor is exact: (k 2^24 + m + 1/2) / n lies at least 1/(2n) >=
/// 2^-13 from every integer (n <= 4096, candidates.count's maximum), and the product with the
/// rounded 1/n, below 2^24, errs by under 2^-27.
inline float stratumOf(float u, uint32_t k, double invN) {
  return float(std::floor((double(k) * 0x1p24 + double(u) * 0x1p24 + 0.5) * invN)) * 0x1p-24f;
}

/// Index i < n of one uniform number u = k / 2^24, n <= 2^24, with its exact pmf: i =
/// floor(u n) (exact in doubles: 24 by 24 significant bits), so index i takes the k in
/// [ceil(i 2^24 / n), ceil((i + 1) 2^24 / n)): q or q + 1 of them (2^24 = q n + r, r indices
/// with q + 1). pmf(i) is that count over 2^24: 1/n where n divides 2^24, otherwise within 1/q
/// of it relatively (0.14% at 24,000 emitters, 6% at a million), and estimators that divide by
/// the pmf returned stay unbiased at any n.
class ListIndex {
 public:
  ListIndex() = default;
  /// Inline: made at every shading point (its fields read at once, where an out-of-line
  /// constructor's narrow stores stall the wider loads that copy them).
  explicit ListIndex(uint32_t n) : n_(n) {
    constexpr uint32_t S = uint32_t(kUnits);
    if (n == 0 || n > S) badLength();
    const uint32_t q = S / n;  // in 32 bits
    r_ = S - q * n, s_ = r_ == 0 ? 0 : n - r_;
    pWide_ = float(double(q + 1) * 0x1p-24), pNarrow_ = float(double(q) * 0x1p-24);
  }
  uint32_t size() const { return n_; }
  uint32_t sample(float u) const { return uniformIndexOf(u, n_); }
  /// Index i takes q + 1 numbers where a multiple of n lies in [i r, (i + 1) r), that is where
  /// (i (n - r)) mod n < r: by arithmetic, for a length known only where it is drawn (a list
  /// made at a shading point; construction costs one division).
  bool wide(uint32_t i) const { return (uint64_t(i) * s_) % n_ < r_; }
  float pmf(uint32_t i) const { return wide(i) ? pWide_ : pNarrow_; }
  /// visit(i, pmf(i)) for every index i < n, in order (the same values, without a division
  /// each: (i s) mod n grows by s a step).
  template <class Visit>
  void pmfs(const Visit& visit) const {
    uint32_t rest = 0;  // (i s) mod n
    for (uint32_t i = 0; i < n_; ++i) {
      visit(i, rest < r_ ? pWide_ : pNarrow_);
      rest += s_;
      if (rest >= n_) rest -= n_;
    }
  }
  /// What the SIMD kernel (simd::drawFromList) takes: n, r, n - r (mod n) and the two pmfs.
  uint32_t r() const { return r_; }
  uint32_t s() const { return s_; }
  float pWide() const { return pWide_; }
  float pNarrow() const { return pNarrow_; }

 private:
  [[noreturn, gnu::cold]] static void badLength();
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
