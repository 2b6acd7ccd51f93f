#include "core/sampling.h"

#include <stdexcept>

#if defined(__AVX512F__) && defined(__AVX512DQ__)
#include <immintrin.h>
#endif

namespace restir {

#if defined(__AVX512F__) && defined(__AVX512DQ__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // GCC 12 on the intrinsics' pass-through operand
namespace {
/// mix64 of 8 words.
__m512i mix64x8(__m512i z) {
  z = _mm512_add_epi64(z, _mm512_set1_epi64(int64_t(0x9e3779b97f4a7c15ull)));
  z = _mm512_mullo_epi64(_mm512_xor_si512(z, _mm512_srli_epi64(z, 30)),
                         _mm512_set1_epi64(int64_t(0xbf58476d1ce4e5b9ull)));
  z = _mm512_mullo_epi64(_mm512_xor_si512(z, _mm512_srli_epi64(z, 27)),
                         _mm512_set1_epi64(int64_t(0x94d049bb133111ebull)));
  return _mm512_xor_si512(z, _mm512_srli_epi64(z, 31));
}
/// The low 32 bits of two times 8 words, in 16 lanes.
__m512i low32(__m512i lo, __m512i hi) {
  return _mm512_inserti64x4(_mm512_castsi256_si512(_mm512_cvtepi64_epi32(lo)), _mm512_cvtepi64_epi32(hi), 1);
}
}  // namespace
#endif

void sampleDiscRejectionLanes(const uint64_t* key, uint32_t* dim, int lanes, int k, float (*dx)[kDiscLanes],
                              float (*dy)[kDiscLanes]) {
  if (lanes <= 0 || k <= 0) return;
  if (lanes > kDiscLanes || k > 64) throw std::logic_error("sampleDiscRejectionLanes: more than 16 lanes or 64 points");
#if defined(__AVX512F__) && defined(__AVX512DQ__)
  // Try t of every lane at once: hash(key, dim + t), its two numbers, the disc test, and the
  // accepted points scattered to row got[l] of their lane (sampleDiscRejection's operations).
  const __mmask16 active = __mmask16((1u << lanes) - 1u);
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i keyLo = _mm512_maskz_loadu_epi64(__mmask8(active), key);
  const __m512i keyHi = _mm512_maskz_loadu_epi64(__mmask8(active >> 8), key + 8);
  const __m512i d0 = _mm512_maskz_loadu_epi32(active, dim), step = _mm512_set1_epi64(int64_t(Sampler::kDimStep));
  const __m512i mask24 = _mm512_set1_epi64(0xffffff), count = _mm512_set1_epi32(k), inc = _mm512_set1_epi32(1);
  const __m512 scale = _mm512_set1_ps(0x1p-24f), two = _mm512_set1_ps(2.0f), one = _mm512_set1_ps(1.0f);
  __m512i got = _mm512_setzero_si512(), last = _mm512_setzero_si512();
  uint32_t t = 0;
  for (__mmask16 need = active; need != 0; need = active & _mm512_cmplt_epi32_mask(got, count)) {
    const __m512i d = _mm512_add_epi32(d0, _mm512_set1_epi32(int(t)));
    const __m512i dLo = _mm512_cvtepu32_epi64(_mm512_castsi512_si256(d));
    const __m512i dHi = _mm512_cvtepu32_epi64(_mm512_extracti64x4_epi64(d, 1));
    const __m512i hLo = mix64x8(_mm512_xor_si512(keyLo, _mm512_mullo_epi64(dLo, step)));
    const __m512i hHi = mix64x8(_mm512_xor_si512(keyHi, _mm512_mullo_epi64(dHi, step)));
    // first(h) and second(h): 24-bit integers, converted exactly.
    const __m512i a = low32(_mm512_srli_epi64(hLo, 40), _mm512_srli_epi64(hHi, 40));
    const __m512i b =
        low32(_mm512_and_si512(_mm512_srli_epi64(hLo, 8), mask24), _mm512_and_si512(_mm512_srli_epi64(hHi, 8), mask24));
    const __m512 x = _mm512_sub_ps(_mm512_mul_ps(two, _mm512_mul_ps(_mm512_cvtepi32_ps(a), scale)), one);
    const __m512 y = _mm512_sub_ps(_mm512_mul_ps(two, _mm512_mul_ps(_mm512_cvtepi32_ps(b), scale)), one);
    const __m512 r2 = _mm512_add_ps(_mm512_mul_ps(x, x), _mm512_mul_ps(y, y));
    const __mmask16 take = need & _mm512_cmp_ps_mask(r2, one, _CMP_NGT_UQ);  // !(r2 > 1)
    const __m512i at = _mm512_add_epi32(_mm512_slli_epi32(got, 4), lane);    // row got, column l
    _mm512_mask_i32scatter_ps(&dx[0][0], take, at, x, 4);
    _mm512_mask_i32scatter_ps(&dy[0][0], take, at, y, 4);
    got = _mm512_mask_add_epi32(got, take, got, inc);
    last = _mm512_mask_mov_epi32(last, take, d);
    ++t;
  }
  // The stream goes on just after the k-th accepted try.
  _mm512_mask_storeu_epi32(dim, active, _mm512_add_epi32(last, inc));
#pragma GCC diagnostic pop
#else
  for (int l = 0; l < lanes; ++l) {
    Sampler rng = Sampler::resume(key[l], dim[l]);
    Vec2 d[64];
    sampleDiscRejection(rng, k, d);
    for (int i = 0; i < k; ++i) dx[i][l] = d[i].x, dy[i][l] = d[i].y;
    dim[l] = rng.dimension();
  }
#endif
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
