// Random streams and weighted reservoirs in lanes: the hashes of a block of dimensions, the 16
// lanes' running sums of StreamingLanes.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/stream_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <cstring>

#include "core/rng.h"
#include "core/sampling.h"
#include "simd/kernels.h"
#include "simd/ops-inl.h"
#include "simd/random-inl.h"
#include "simd/targets.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

/// Stores the n - i (at most Lanes(d)) first lanes of v at h + i.
template <class D64>
HWY_INLINE void StorePrefix(D64 d, hn::Vec<D64> v, size_t i, size_t n, uint64_t* h) {
  if (i + hn::Lanes(d) <= n) {
    hn::StoreU(v, d, h + i);
  } else {
    HWY_ALIGN uint64_t rest[HWY_MAX_BYTES / 8];
    hn::Store(v, d, rest);
    std::memcpy(h + i, rest, (n - i) * sizeof(uint64_t));
  }
}

void Hashes(uint64_t key, uint32_t d0, int n, uint64_t* h) {
  const hn::ScalableTag<uint64_t> d;
  const size_t N = hn::Lanes(d), count = size_t(n);
  const auto vKey = hn::Set(d, key);
  if (uint64_t(d0) + count <= (uint64_t(1) << 32)) {
    // No dimension wraps past 2^32: dim kDimStep (mod 2^64) grows by kDimStep per dimension,
    // so the products are sums (the same words as Sampler::hash, without its first multiply).
    const uint64_t step = Sampler::kDimStep;
    HWY_ALIGN uint64_t first[HWY_MAX_BYTES / 8];
    for (size_t l = 0; l < N; ++l) first[l] = (uint64_t(d0) + l) * step;
    auto product = hn::Load(d, first);
    const auto stride = hn::Set(d, uint64_t(N) * step);
    for (size_t i = 0; i < count; i += N, product = hn::Add(product, stride))
      StorePrefix(d, Mix64(d, hn::Xor(vKey, product)), i, count, h);
    return;
  }
  const auto low32 = hn::Set(d, 0xffffffffull), stride = hn::Set(d, uint64_t(N));
  auto dims = hn::Add(hn::Set(d, uint64_t(d0)), hn::Iota(d, 0));  // d0 + i of the vector's lanes
  for (size_t i = 0; i < count; i += N, dims = hn::Add(dims, stride)) {
    // The dimension d0 + i in 32 bits, as Sampler::hash takes it.
    StorePrefix(d, Hash(d, vKey, hn::And(dims, low32)), i, count, h);
  }
}

/// CandidateNumbers of candidates j .. j + Lanes(d64) - 1 (words at h + 2 j).
template <class D64>
HWY_INLINE void CandidateNumbersOf(D64 d64, const uint64_t* h, float* uE, float* bx, float* by, float* uR) {
  const hn::Rebind<float, D64> d;  // as many lanes as d64
  auto first = [&](hn::Vec<D64> v) { return Unit24(d, First24(d64, v)); };
  auto second = [&](hn::Vec<D64> v) { return Unit24(d, Second24(d64, v)); };
  hn::Vec<D64> even, odd;
  hn::LoadInterleaved2(d64, h, even, odd);
  const auto u1 = second(even), u2 = first(odd);
  const auto su = hn::Sqrt(u1);  // sampleTriangleUniform
  hn::StoreU(first(even), d, uE);
  hn::StoreU(hn::Mul(su, hn::Sub(hn::Set(d, 1.0f), u2)), d, bx);
  hn::StoreU(hn::Mul(su, u2), d, by);
  hn::StoreU(second(odd), d, uR);
}

void CandidateNumbers(const uint64_t* h, int nb, float* uE, float* bx, float* by, float* uR) {
  const hn::ScalableTag<uint64_t> d64;
  const size_t N = hn::Lanes(d64), n = size_t(nb);
  size_t j = 0;
  for (; j + N <= n; j += N) CandidateNumbersOf(d64, h + 2 * j, uE + j, bx + j, by + j, uR + j);
  if (j == n) return;
  // The last, partial vector through buffers.
  const size_t rest = n - j;
  HWY_ALIGN uint64_t words[2 * HWY_MAX_BYTES / 8] = {};
  HWY_ALIGN float out[4][HWY_MAX_BYTES / 8];
  std::memcpy(words, h + 2 * j, 2 * rest * sizeof(uint64_t));
  CandidateNumbersOf(d64, words, out[0], out[1], out[2], out[3]);
  std::memcpy(uE + j, out[0], rest * sizeof(float));
  std::memcpy(bx + j, out[1], rest * sizeof(float));
  std::memcpy(by + j, out[2], rest * sizeof(float));
  std::memcpy(uR + j, out[3], rest * sizeof(float));
}

void Strata(const float* u, uint32_t k0, double invN, int n, float* out) {
  const hn::ScalableTag<double> dd;
  const hn::Rebind<float, decltype(dd)> df;  // as many lanes as dd
  const size_t N = hn::Lanes(dd), count = size_t(n);
  const auto scale = hn::Set(dd, 0x1p24), half = hn::Set(dd, 0.5), inv = hn::Set(dd, invN),
             step = hn::Set(dd, double(N));
  const auto unit = hn::Set(df, 0x1p-24f);
  auto k = hn::Add(hn::Set(dd, double(k0)), hn::Iota(dd, 0));
  // stratumOf's operations, each exact below 2^37 but the product (so the same bits).
  auto strata = [&](hn::Vec<decltype(df)> uv) {
    const auto m = hn::Mul(hn::PromoteTo(dd, uv), scale);
    const auto v = hn::Floor(hn::Mul(hn::Add(hn::Add(hn::Mul(k, scale), m), half), inv));
    return hn::Mul(hn::DemoteTo(df, v), unit);
  };
  size_t j = 0;
  for (; j + N <= count; j += N, k = hn::Add(k, step)) hn::StoreU(strata(hn::LoadU(df, u + j)), df, out + j);
  if (j == count) return;
    // The last, partial vector (runs are short): masked loads and stores where they touch only
    // their lanes (AVX-512), else one by one (they may read and write a whole vector there).
#if HWY_MEM_OPS_MIGHT_FAULT
  for (; j < count; ++j) out[j] = stratumOf(u[j], k0 + uint32_t(j), invN);
#else
  const auto first = hn::FirstN(df, count - j);
  hn::BlendedStore(strata(hn::MaskedLoad(first, df, u + j)), first, df, out + j);
#endif
}

/// op(d, at, out + j) for the vectors of n floats, at[k] = in[k] + j; the last, partial vector
/// through zero-filled buffers (only its first lanes reach out).
template <size_t K, class Op>
HWY_INLINE void ForEachVector(const float* const (&in)[K], int n, float* out, const Op& op) {
  const hn::ScalableTag<float> d;
  const size_t N = hn::Lanes(d), count = size_t(n);
  const float* at[K];
  size_t j = 0;
  for (; j + N <= count; j += N) {
    for (size_t k = 0; k < K; ++k) at[k] = in[k] + j;
    op(d, at, out + j);
  }
  if (j == count) return;
  const size_t rest = count - j;
  HWY_ALIGN float buffer[K][HWY_MAX_BYTES / 4] = {}, result[HWY_MAX_BYTES / 4];
  for (size_t k = 0; k < K; ++k) std::memcpy(buffer[k], in[k] + j, rest * sizeof(float)), at[k] = buffer[k];
  op(d, at, result);
  std::memcpy(out + j, result, rest * sizeof(float));
}

void RisWeights(const float* pHat, const float* pmf, const float* area, float invM, int n, float* w) {
  const float* const in[3] = {pHat, pmf, area};
  ForEachVector(in, n, w, [invM](auto d, const float* const* at, float* out) {
    const auto p = hn::LoadU(d, at[0]);
    const auto v = hn::Div(hn::Mul(hn::Mul(p, hn::Set(d, invM)), hn::LoadU(d, at[2])), hn::LoadU(d, at[1]));
    hn::StoreU(hn::IfThenElseZero(hn::Gt(p, hn::Zero(d)), v), d, out);
  });
}

void BothWeights(const float* pHat, const float* pmf, const float* area, const float* pB, float M, float N, int n,
                 float* w) {
  const float* const in[4] = {pHat, pmf, area, pB};
  ForEachVector(in, n, w, [M, N](auto d, const float* const* at, float* out) {
    const auto p = hn::LoadU(d, at[0]);
    const auto pL = hn::Div(hn::LoadU(d, at[1]), hn::LoadU(d, at[2]));
    const auto both = hn::Add(hn::Mul(hn::Set(d, M), pL), hn::Mul(hn::Set(d, N), hn::LoadU(d, at[3])));
    hn::StoreU(hn::IfThenElseZero(hn::Gt(p, hn::Zero(d)), hn::Div(p, both)), d, out);
  });
}

void StreamLanes(const float* w, const float* u, int n, float* wSum, int32_t* kept) {
  const DF d;
  const DI di;
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d)) {
    VF sum = hn::LoadU(d, wSum + l0);
    VI k = hn::LoadU(di, kept + l0);
    for (int j = 0; j < n; ++j) {
      const VF wj = hn::LoadU(d, w + size_t(j) * 16 + l0), uj = hn::LoadU(d, u + size_t(j) * 16 + l0);
      const MF positive = hn::Gt(wj, hn::Zero(d));
      sum = hn::Add(sum, hn::IfThenElseZero(positive, wj));  // + 0: as a skipped update
      const MF keep = hn::And(positive, hn::Lt(hn::Mul(uj, sum), wj));
      k = hn::IfThenElse(hn::RebindMask(di, keep), hn::Set(di, j), k);
    }
    hn::StoreU(sum, d, wSum + l0);
    hn::StoreU(k, di, kept + l0);
  }
}

uint32_t TargetLanesOn(const uint32_t* use, const uint32_t* sample, const float* M, const uint32_t* emitter,
                       uint32_t* on, uint32_t* e) {
  const DF d;
  const DU du;
  const VU one = hn::Set(du, 1u);
  uint32_t count = 0;
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d)) {
    const MF m = TakesSample(use + l0, sample + l0, M + l0);
    const auto mu = hn::RebindMask(du, m);
    hn::StoreU(hn::IfThenElseZero(mu, one), du, on + l0);
    hn::StoreU(hn::IfThenElseZero(mu, hn::LoadU(du, emitter + l0)), du, e + l0);
    count += uint32_t(hn::CountTrue(d, m));
  }
  return count;
}

void OnLanes(const uint32_t* on, const float* value, float* out) {
  const DF d;
  const DU du;
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d))
    hn::StoreU(
        hn::IfThenElseZero(hn::RebindMask(d, hn::Ne(hn::LoadU(du, on + l0), hn::Zero(du))), hn::LoadU(d, value + l0)),
        d, out + l0);
}

void LaneKeys(uint64_t frameKey, const size_t* pixel, uint32_t sample, uint64_t* key) {
  const hn::ScalableTag<uint64_t> d;
  const size_t N = hn::Lanes(d);
  static_assert(sizeof(size_t) == sizeof(uint64_t));
  const auto f = hn::Set(d, frameKey), s = hn::Set(d, uint64_t(sample));
  for (size_t l = 0; l < 16; l += N) {
    // mix64(mix64(f ^ pixel) ^ sample), as Sampler::keyOf.
    const auto p = hn::LoadU(d, reinterpret_cast<const uint64_t*>(pixel) + l);
    hn::StoreU(Mix64(d, hn::Xor(Mix64(d, hn::Xor(f, p)), s)), d, key + l);
  }
}

/// discOffsetsLanes: each vector of lanes hashes its streams' next dimension, then gathers its
/// k points from the table with discOffsetsOf's symmetry (the high bits of the hash: 13 of start,
/// the swap of the coordinates, the two signs).
void DiscOffsetsLanes(const uint64_t* key, uint32_t* dim, int lanes, int k, const float* table, uint32_t size,
                      float (*dx)[16], float (*dy)[16]) {
  const DF d;
  const DU du;
  const DI di;
  const hn::Repartition<uint64_t, DU> d64;
  const hn::Rebind<uint32_t, decltype(d64)> d32;
  const size_t N = hn::Lanes(d);
  const auto one = hn::Set(du, 1u), sign = hn::Set(du, 0x80000000u), mask = hn::Set(du, size - 1);
  for (size_t l = 0; l < size_t(lanes); l += N) {
    const size_t inUse = std::min(N, size_t(lanes) - l);
    const auto use = hn::FirstN(du, inUse);
    const VU dims = hn::LoadU(du, dim + l);
    VU64 hLo, hHi;
    LaneHashes(dims, key + l, hLo, hHi);
    // The hashes' upper 32 bits: h >> 51 is top >> 19, bit 48 of h is bit 16 of top, and so on.
    const VU top =
        hn::Combine(du, hn::TruncateTo(d32, hn::ShiftRight<32>(hHi)), hn::TruncateTo(d32, hn::ShiftRight<32>(hLo)));
    const VU start = hn::ShiftRight<19>(top), swap = hn::And(hn::ShiftRight<16>(top), one);
    const VU flipX = hn::And(hn::ShiftLeft<14>(top), sign), flipY = hn::And(hn::ShiftLeft<13>(top), sign);
    for (int i = 0; i < k; ++i) {
      const VU at = hn::And(hn::Add(start, hn::Set(du, uint32_t(i))), mask);
      const VU first = hn::Add(hn::Add(at, at), swap), second = hn::Xor(first, one);  // 2 at + (swap ^ 1)
      const VU x = hn::Xor(hn::BitCast(du, hn::GatherIndex(d, table, hn::BitCast(di, first))), flipX);
      const VU y = hn::Xor(hn::BitCast(du, hn::GatherIndex(d, table, hn::BitCast(di, second))), flipY);
      if (inUse == N) {
        hn::StoreU(hn::BitCast(d, x), d, dx[i] + l);
        hn::StoreU(hn::BitCast(d, y), d, dy[i] + l);
      } else {  // the lanes past `lanes` untouched
        hn::BlendedStore(hn::BitCast(d, x), hn::RebindMask(d, use), d, dx[i] + l);
        hn::BlendedStore(hn::BitCast(d, y), hn::RebindMask(d, use), d, dy[i] + l);
      }
    }
    hn::StoreU(hn::IfThenElse(use, hn::Add(dims, one), dims), du, dim + l);
  }
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(Hashes);
HWY_EXPORT(StreamLanes);
HWY_EXPORT(CandidateNumbers);
HWY_EXPORT(RisWeights);
HWY_EXPORT(BothWeights);
HWY_EXPORT(Strata);

bool strata(const float* u, uint32_t k0, double invN, int n, float* out) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(Strata)(u, k0, invN, n, out);
  return true;
}

bool candidateNumbers(const uint64_t* h, int nb, float* uE, float* bx, float* by, float* uR) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(CandidateNumbers)(h, nb, uE, bx, by, uR);
  return true;
}

bool risWeights(const float* pHat, const float* pmf, const float* area, float invM, int n, float* w) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(RisWeights)(pHat, pmf, area, invM, n, w);
  return true;
}

bool bothWeights(const float* pHat, const float* pmf, const float* area, const float* pB, float M, float N, int n,
                 float* w) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(BothWeights)(pHat, pmf, area, pB, M, N, n, w);
  return true;
}
HWY_EXPORT(LaneKeys);
HWY_EXPORT(DiscOffsetsLanes);
HWY_EXPORT(TargetLanesOn);
HWY_EXPORT(OnLanes);

bool targetLanesOn(const uint32_t* use, const uint32_t* sample, const float* M, const uint32_t* emitter, uint32_t* on,
                   uint32_t* e, uint32_t* count) {
  if (scalarPinned()) return false;
  *count = HWY_DYNAMIC_DISPATCH(TargetLanesOn)(use, sample, M, emitter, on, e);
  return true;
}

bool onLanes(const uint32_t* on, const float* value, float* out) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(OnLanes)(on, value, out);
  return true;
}

bool laneKeys(uint64_t frameKey, const size_t* pixel, uint32_t sample, uint64_t* key) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(LaneKeys)(frameKey, pixel, sample, key);
  return true;
}

bool discOffsetsLanes(const uint64_t* key, uint32_t* dim, int lanes, int k, const float* table, uint32_t size,
                      float (*dx)[16], float (*dy)[16]) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(DiscOffsetsLanes)(key, dim, lanes, k, table, size, dx, dy);
  return true;
}

bool hashes(uint64_t key, uint32_t d0, int n, uint64_t* h) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(Hashes)(key, d0, n, h);
  return true;
}

bool streamLanes(const float* w, const float* u, int n, float* wSum, int32_t* kept) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(StreamLanes)(w, u, n, wSum, kept);
  return true;
}

}  // namespace restir::simd
#endif
