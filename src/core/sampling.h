// Sampling routines. Each takes explicit uniform numbers in [0,1) and states the measure of
// the density it returns, so that tests can compare frequencies with densities.
#pragma once
#include <cstdint>
#include <vector>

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

/// Walker's alias table over non-negative weights (Vose's construction).
/// sample(u) returns an index i with probability pmf(i) = w_i / sum(w).
class AliasTable {
 public:
  AliasTable() = default;
  explicit AliasTable(const std::vector<double>& weights);
  uint32_t sample(float u) const {
    const size_t n = bins_.size();
    float x = u * float(n);
    uint32_t i = std::min(uint32_t(x), uint32_t(n - 1));
    return x - float(i) < bins_[i].q ? i : bins_[i].alias;
  }
  float pmf(uint32_t i) const { return pmf_[i]; }
  size_t size() const { return pmf_.size(); }
  bool empty() const { return pmf_.empty(); }

 private:
  struct Bin {
    float q;         // probability of keeping the bin's own index
    uint32_t alias;  // index taken otherwise
  };
  std::vector<Bin> bins_;
  std::vector<float> pmf_;
};

}  // namespace restir
