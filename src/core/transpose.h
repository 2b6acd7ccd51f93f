// 16 x 16 transposes of floats, for loops that turn 16 records (or 16 pixels' rows) into
// structure-of-arrays lanes. The values are moved, never computed, so results do not depend on
// which form runs.
#pragma once
#include <cstddef>
#ifdef __AVX512F__
#include <immintrin.h>
#endif

namespace restir {

#ifdef __AVX512F__
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // GCC 12 on the intrinsics' pass-through operand
/// out[j] = column j of the 16 x 16 matrix whose row i is in[i] (in registers).
[[gnu::always_inline]] inline void transpose16x16(const __m512 in[16], __m512 out[16]) {
  __m512 r[16], t[16];
  for (int i = 0; i < 16; i += 2)
    t[i] = _mm512_unpacklo_ps(in[i], in[i + 1]), t[i + 1] = _mm512_unpackhi_ps(in[i], in[i + 1]);
  for (int i = 0; i < 16; i += 4)
    for (int k = 0; k < 2; ++k) {
      __m512d lo = _mm512_castps_pd(t[i + k]), hi = _mm512_castps_pd(t[i + k + 2]);
      r[i + 2 * k] = _mm512_castpd_ps(_mm512_unpacklo_pd(lo, hi));
      r[i + 2 * k + 1] = _mm512_castpd_ps(_mm512_unpackhi_pd(lo, hi));
    }
  // r[4q + m] holds column 4k + m of rows 4q..4q+3 in 128-bit lane k.
  for (int m = 0; m < 4; ++m) {
    __m512 v0 = _mm512_shuffle_f32x4(r[m], r[4 + m], 0x88), v1 = _mm512_shuffle_f32x4(r[m], r[4 + m], 0xdd);
    __m512 v2 = _mm512_shuffle_f32x4(r[8 + m], r[12 + m], 0x88), v3 = _mm512_shuffle_f32x4(r[8 + m], r[12 + m], 0xdd);
    out[m] = _mm512_shuffle_f32x4(v0, v2, 0x88);
    out[4 + m] = _mm512_shuffle_f32x4(v1, v3, 0x88);
    out[8 + m] = _mm512_shuffle_f32x4(v0, v2, 0xdd);
    out[12 + m] = _mm512_shuffle_f32x4(v1, v3, 0xdd);
  }
}
#pragma GCC diagnostic pop
#endif

/// 16 rows of n floats (row l at in + l * stride) to n rows of 16 (out[i * 16 + l] =
/// in[l * stride + i]).
inline void transposeRows16(const float* in, size_t stride, int n, float* out) {
  int i0 = 0;
#ifdef __AVX512F__
  for (; i0 + 16 <= n; i0 += 16) {
    __m512 r[16], c[16];
    for (int l = 0; l < 16; ++l) r[l] = _mm512_loadu_ps(in + size_t(l) * stride + i0);
    transpose16x16(r, c);
    for (int j = 0; j < 16; ++j) _mm512_storeu_ps(out + size_t(i0 + j) * 16, c[j]);
  }
#endif
  for (int l = 0; l < 16; ++l)
    for (int i = i0; i < n; ++i) out[size_t(i) * 16 + l] = in[size_t(l) * stride + i];
}

}  // namespace restir
