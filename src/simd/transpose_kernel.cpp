// 16 rows to 16 columns: the candidates' weights and keep numbers, lane-major as each pixel
// draws them, to candidate-major rows for StreamingLanes.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/transpose_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "simd/kernels.h"
#include "simd/ops-inl.h"
#include "simd/targets.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

void TransposeRows16(const float* in, size_t stride, int n, float* out) {
  const DF d;
  const size_t N = hn::Lanes(d);
  int i = 0;
  for (; i + 4 <= n; i += 4)
    for (size_t l0 = 0; l0 < 16; l0 += N) {
      // Columns i..i+3 of rows l0..: each row's quad, transposed in registers.
      const float* rows[16];
      for (size_t l = 0; l < N; ++l) rows[l] = in + (l0 + l) * stride + size_t(i);
      VF q[4];
      LoadQuadsTransposed(rows, q);
      for (int c = 0; c < 4; ++c) hn::StoreU(q[c], d, out + size_t(i + c) * 16 + l0);
    }
  for (; i < n; ++i)
    for (size_t l = 0; l < 16; ++l) out[size_t(i) * 16 + l] = in[l * stride + size_t(i)];
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(TransposeRows16);

bool transposeRows16(const float* in, size_t stride, int n, float* out) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(TransposeRows16)(in, stride, n, out);
  return true;
}
}  // namespace restir::simd
#endif
