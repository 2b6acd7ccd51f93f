#include "core/sampling.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "simd/kernels.h"

namespace restir {

const float* discTable() {
  static const std::vector<float> table = [] {
    // R2: the n-th point (frac(1/2 + n / g), frac(1/2 + n / g^2)), g the plastic number, the
    // real root of g^3 = g + 1 (Roberts 2018), in doubles; n from 1 on.
    const double g = 1.32471795724474602596, a1 = 1.0 / g, a2 = 1.0 / (g * g);
    std::vector<float> t;
    t.reserve(2 * kDiscTableSize);
    for (uint64_t n = 1; t.size() < 2 * kDiscTableSize; ++n) {
      const double x = 0.5 + a1 * double(n), y = 0.5 + a2 * double(n);
      const float px = float(2.0 * (x - std::floor(x)) - 1.0), py = float(2.0 * (y - std::floor(y)) - 1.0);
      if (!(px * px + py * py > 1.0f)) t.push_back(px), t.push_back(py);
    }
    return t;
  }();
  return table.data();
}

void sampleDiscOffsetsLanes(const uint64_t* key, uint32_t* dim, int lanes, int k, float (*dx)[kDiscLanes],
                            float (*dy)[kDiscLanes]) {
  if (lanes <= 0 || k <= 0) return;
  if (lanes > kDiscLanes || k > 64) throw std::logic_error("sampleDiscOffsetsLanes: more than 16 lanes or 64 points");
  static_assert(kDiscLanes == 16 && (kDiscTableSize & (kDiscTableSize - 1)) == 0, "the kernel's lanes and mask");
  if (simd::discOffsetsLanes(key, dim, lanes, k, discTable(), kDiscTableSize, dx, dy)) return;
  for (int l = 0; l < lanes; ++l)
    discOffsetsOf(Sampler::hash(key[l], dim[l]++), k, [&](int i, float x, float y) { dx[i][l] = x, dy[i][l] = y; });
}

void ListIndex::badLength() { throw std::invalid_argument("ListIndex, UniformIndex: n must be in [1, 2^24]"); }

UniformIndex::UniformIndex(uint32_t n) : widths_(n), wide_((size_t(n) + 31) / 32, 0) {
  for (uint32_t i = 0; i < n; ++i)
    if (widths_.wide(i)) wide_[i >> 5] |= 1u << (i & 31);
}

void UniformIndex::sampleBlock(const float* u, int n, uint32_t* index, float* pmf) const {
  if (simd::uniformIndices(widths_, u, n, index, pmf)) return;
  for (int j = 0; j < n; ++j) pmf[j] = this->pmf(index[j] = sample(u[j]));
}

void UniformIndex::pmfBlock(const uint32_t* index, int n, float* pmf) const {
  if (simd::uniformPmfs(wide_.data(), widths_.pNarrow(), widths_.pWide(), index, n, pmf)) return;
  for (int j = 0; j < n; ++j) pmf[j] = this->pmf(index[j]);
}

void AliasTable::sampleBlock(const float* u, int n, uint32_t* index, float* pmf) const {
  static_assert(sizeof(Bin) == 2 * sizeof(uint32_t));
  if (simd::aliasIndices(reinterpret_cast<const uint32_t*>(bins_.data()), pmf_.data(), uint32_t(bins_.size()), u, n,
                         index, pmf))
    return;
  for (int j = 0; j < n; ++j) pmf[j] = pmf_[index[j] = sample(u[j])];
}

AliasTable::AliasTable(const std::vector<double>& weights) {
  const size_t n = weights.size();
  if (n == 0) return;
  if (n > kUnits) throw std::invalid_argument("AliasTable: more than 2^24 weights");
  double sum = 0;
  for (double w : weights) {
    if (!(w >= 0) || !std::isfinite(w)) throw std::invalid_argument("AliasTable: negative or non-finite weight");
    sum += w;
  }
  if (!(sum > 0)) throw std::invalid_argument("AliasTable: all weights are zero");
  // 1. Vose: each bin's share q of its own index, the rest to its alias.
  std::vector<double> scaled(n), q(n, 1.0);
  std::vector<uint32_t> alias(n), small, large;
  for (size_t i = 0; i < n; ++i) {
    scaled[i] = weights[i] / sum * double(n);
    alias[i] = uint32_t(i);
    (scaled[i] < 1.0 ? small : large).push_back(uint32_t(i));
  }
  // Pair each under-full bin with an over-full one; leftovers of round-off keep q = 1.
  while (!small.empty() && !large.empty()) {
    uint32_t s = small.back(), l = large.back();
    small.pop_back();
    q[s] = scaled[s], alias[s] = l;
    scaled[l] = (scaled[l] + scaled[s]) - 1.0;
    if (scaled[l] < 1.0) {
      large.pop_back();
      small.push_back(l);
    }
  }
  // A zero weight never keeps its bin (round-off can leave one at q = 1): its alias is the
  // heaviest index.
  const uint32_t heaviest = uint32_t(std::max_element(weights.begin(), weights.end()) - weights.begin());
  for (size_t i = 0; i < n; ++i)
    if (weights[i] == 0) q[i] = 0, alias[i] = alias[i] == i ? heaviest : alias[i];
  // 2. In integers: bin i holds the k in [k0, k1), k0 = ceil(i 2^24 / n), whose rests k n - i 2^24
  //    are r0, r0 + n, ... (r0 < n); those below the threshold T keep i. The pmf counts them.
  constexpr uint64_t S = kUnits;
  std::vector<uint64_t> count(n, 0);
  bins_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const uint64_t k0 = (uint64_t(i) * S + n - 1) / n, k1 = (uint64_t(i + 1) * S + n - 1) / n;
    const uint64_t r0 = k0 * n - uint64_t(i) * S, inBin = k1 - k0;
    uint64_t T = uint64_t(std::llround(q[i] * double(S)));
    if (weights[i] > 0) T = std::max(T, r0 + 1);  // keeps a positive weight's index reachable
    T = std::min(T, S);
    const uint64_t kept = T <= r0 ? 0 : std::min(inBin, (T - r0 + n - 1) / n);
    bins_[i] = {uint32_t(T), alias[i]};
    count[i] += kept;
    count[alias[i]] += inBin - kept;
  }
  pmf_.resize(n);
  for (size_t i = 0; i < n; ++i) pmf_[i] = float(double(count[i]) * 0x1p-24);
}

}  // namespace restir
