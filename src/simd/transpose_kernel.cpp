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

template <class D = DF>
HWY_INLINE void TransposeRows16Of(const float* in, size_t stride, int n, float* out) {
  const D d;
  const size_t N = hn::Lanes(d);
  int i = 0;
  if constexpr (hn::MaxLanes(D()) == 16) {
    // Columns i..i+15: each row's 16 values are one vector, transposed in registers.
    for (; i + 16 <= n; i += 16) {
      hn::Vec<D> c[16];
      LoadRows16Transposed(
          d, [&](size_t l) { return in + l * stride + size_t(i); }, c);
      for (int k = 0; k < 16; ++k) hn::StoreU(c[k], d, out + size_t(i + k) * 16);
    }
  }
  for (; i + 4 <= n; i += 4)
    for (size_t l0 = 0; l0 < 16; l0 += N) {
      // Columns i..i+3 of rows l0..: each row's quad, transposed in registers.
      hn::Vec<D> q[4];
      LoadQuadsTransposed([&](size_t l) { return in + (l0 + l) * stride + size_t(i); }, q);
      for (int c = 0; c < 4; ++c) hn::StoreU(q[c], d, out + size_t(i + c) * 16 + l0);
    }
  for (; i < n; ++i)
    for (size_t l = 0; l < 16; ++l) out[size_t(i) * 16 + l] = in[l * stride + size_t(i)];
}

void TransposeRows16(const float* in, size_t stride, int n, float* out) { TransposeRows16Of(in, stride, n, out); }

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
