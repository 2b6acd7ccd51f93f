#include "core/sampling.h"

#include <stdexcept>

#include "simd/kernels.h"

namespace restir {

void sampleDiscRejectionLanes(const uint64_t* key, uint32_t* dim, int lanes, int k, float (*dx)[kDiscLanes],
                              float (*dy)[kDiscLanes]) {
  if (lanes <= 0 || k <= 0) return;
  if (lanes > kDiscLanes || k > 64) throw std::logic_error("sampleDiscRejectionLanes: more than 16 lanes or 64 points");
  if (simd::discLanes(key, dim, lanes, k, dx, dy)) return;
  for (int l = 0; l < lanes; ++l) {
    Sampler rng = Sampler::resume(key[l], dim[l]);
    Vec2 d[64];
    sampleDiscRejection(rng, k, d);
    for (int i = 0; i < k; ++i) dx[i][l] = d[i].x, dy[i][l] = d[i].y;
    dim[l] = rng.dimension();
  }
}

AliasTable::AliasTable(const std::vector<double>& weights) {
  const size_t n = weights.size();
  if (n == 0) return;
  double sum = 0;
  for (double w : weights) {
    if (!(w >= 0) || !std::isfinite(w)) throw std::invalid_argument("AliasTable: negative or non-finite weight");
    sum += w;
  }
  if (!(sum > 0)) throw std::invalid_argument("AliasTable: all weights are zero");
  pmf_.resize(n);
  bins_.resize(n);
  std::vector<double> scaled(n);
  std::vector<uint32_t> small, large;
  for (size_t i = 0; i < n; ++i) {
    pmf_[i] = float(weights[i] / sum);
    scaled[i] = weights[i] / sum * double(n);
    (scaled[i] < 1.0 ? small : large).push_back(uint32_t(i));
  }
  // Pair each under-full bin with an over-full one.
  while (!small.empty() && !large.empty()) {
    uint32_t s = small.back(), l = large.back();
    small.pop_back();
    bins_[s] = {float(scaled[s]), l};
    scaled[l] = (scaled[l] + scaled[s]) - 1.0;
    if (scaled[l] < 1.0) {
      large.pop_back();
      small.push_back(l);
    }
  }
  for (uint32_t i : large) bins_[i] = {1.0f, i};
  for (uint32_t i : small) bins_[i] = {1.0f, i};  // round-off leftovers
}

}  // namespace restir
