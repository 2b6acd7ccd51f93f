// 16 rows to 16 columns, for loops that turn 16 pixels' rows into structure-of-arrays lanes.
// The values are moved, never computed, so results do not depend on which form runs.
#pragma once
#include <cstddef>

#include "simd/kernels.h"

namespace restir {

/// 16 rows of n floats (row l at in + l * stride) to n rows of 16 (out[i * 16 + l] =
/// in[l * stride + i]); simd::transposeRows16 where it runs.
inline void transposeRows16(const float* in, size_t stride, int n, float* out) {
  if (simd::transposeRows16(in, stride, n, out)) return;
  for (int l = 0; l < 16; ++l)
    for (int i = 0; i < n; ++i) out[size_t(i) * 16 + l] = in[size_t(l) * stride + i];
}

}  // namespace restir
