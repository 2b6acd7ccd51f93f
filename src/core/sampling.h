// Sampling routines. Each takes explicit uniform numbers in [0,1) and states the measure of
// the density it returns, so that tests can compare frequencies with densities.
#pragma once
#include <cstdint>
#include <vector>

#include "core/math.h"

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
