// The target function pHat_x(y) = score(f_r L_e G) (estimators/resampling.h targetPdf) of
// many samples at once, with the cosine lobe's density p_B of each where the BSDF candidates'
// weights need it (cosineLobeDensity): the lanes' emitter records (16 floats each) transposed
// in registers to one vector per field.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/target_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <cstring>

#include "core/math.h"
#include "lights/emitters.h"
#include "render/gbuffer.h"
#include "simd/kernels.h"
#include "simd/ops-inl.h"
#include "simd/target-inl.h"
#include "simd/targets.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

/// Lanes j .. j + rest - 1 of array a to out[0 .. N), the lanes past them repeating the last one.
template <class T>
HWY_INLINE void Padded(const T* a, size_t j, size_t rest, size_t N, T* out) {
  for (size_t l = 0; l < N; ++l) out[l] = a[j + std::min(l, rest - 1)];
}

template <bool kLobe, TargetChannels kTarget>
HWY_INLINE void TargetPdfsOf(const Emitter* emitters, const SurfacePoint& sp, const uint32_t* e, const float* bx,
                             const float* by, int n, float* pHat, float* area, float* pB) {
  const DF d;
  const size_t N = hn::Lanes(d);
  const VF x[3] = {hn::Set(d, sp.x.x), hn::Set(d, sp.x.y), hn::Set(d, sp.x.z)};
  const VF nx[3] = {hn::Set(d, sp.n.x), hn::Set(d, sp.n.y), hn::Set(d, sp.n.z)};
  const VF a[3] = {hn::Set(d, sp.albedo.x), hn::Set(d, sp.albedo.y), hn::Set(d, sp.albedo.z)};
  for (size_t j = 0; j < size_t(n); j += N) {
    // The last, partial vector: its other lanes repeat sample n - 1.
    const size_t rest = std::min(N, size_t(n) - j);
    VF f[16], ar, b;
    if (rest == N) {
      LoadRecords(emitters, e + j, f);
      const VF p = TargetOfFields<kLobe, kTarget>(f, hn::LoadU(d, bx + j), hn::LoadU(d, by + j), x, nx, a, ar, &b);
      hn::StoreU(p, d, pHat + j);
      if (area) hn::StoreU(ar, d, area + j);
      if constexpr (kLobe) hn::StoreU(b, d, pB + j);
      continue;
    }
    HWY_ALIGN uint32_t ei[16];
    HWY_ALIGN float bi[16], ci[16], outP[16], outA[16], outB[16];
    Padded(e, j, rest, N, ei), Padded(bx, j, rest, N, bi), Padded(by, j, rest, N, ci);
    LoadRecords(emitters, ei, f);
    const VF p = TargetOfFields<kLobe, kTarget>(f, hn::Load(d, bi), hn::Load(d, ci), x, nx, a, ar, &b);
    hn::Store(p, d, outP);
    hn::Store(ar, d, outA);
    std::memcpy(pHat + j, outP, rest * sizeof(float));
    if (area) std::memcpy(area + j, outA, rest * sizeof(float));
    if constexpr (kLobe) {
      hn::Store(b, d, outB);
      std::memcpy(pB + j, outB, rest * sizeof(float));
    }
  }
}

void TargetPdfs(const Emitter* emitters, TargetChannels target, const SurfacePoint& sp, const uint32_t* e,
                const float* bx, const float* by, int n, float* pHat, float* area, float* pB) {
  withTargetChannels(target, [&](auto k) {
    if (pB)
      TargetPdfsOf<true, decltype(k)::value>(emitters, sp, e, bx, by, n, pHat, area, pB);
    else
      TargetPdfsOf<false, decltype(k)::value>(emitters, sp, e, bx, by, n, pHat, area, nullptr);
  });
}

template <TargetChannels kTarget>
HWY_INLINE void TargetPdfLanesOf(const Emitter* emitters, const uint32_t* e, const float* bx, const float* by,
                                 const float (*x)[16], const float (*nrm)[16], const float (*albedo)[16], float* pHat) {
  const DF d;
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d)) {
    const VF xv[3] = {hn::LoadU(d, x[0] + l0), hn::LoadU(d, x[1] + l0), hn::LoadU(d, x[2] + l0)};
    const VF nv[3] = {hn::LoadU(d, nrm[0] + l0), hn::LoadU(d, nrm[1] + l0), hn::LoadU(d, nrm[2] + l0)};
    const VF av[3] = {hn::LoadU(d, albedo[0] + l0), hn::LoadU(d, albedo[1] + l0), hn::LoadU(d, albedo[2] + l0)};
    VF f[16], ar;
    LoadRecords(emitters, e + l0, f);
    hn::StoreU(TargetOfFields<false, kTarget>(f, hn::LoadU(d, bx + l0), hn::LoadU(d, by + l0), xv, nv, av, ar), d,
               pHat + l0);
  }
}

void TargetPdfLanes(const Emitter* emitters, TargetChannels target, const uint32_t* e, const float* bx, const float* by,
                    const float (*x)[16], const float (*nrm)[16], const float (*albedo)[16], float* pHat) {
  withTargetChannels(target,
                     [&](auto k) { TargetPdfLanesOf<decltype(k)::value>(emitters, e, bx, by, x, nrm, albedo, pHat); });
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(TargetPdfs);
HWY_EXPORT(TargetPdfLanes);

namespace {
/// Any emitter set: records are addressed by pointer.
bool indexable(size_t) { return true; }
}  // namespace

bool targetPdfs(const Emitter* emitters, size_t count, TargetChannels target, const SurfacePoint& sp, const uint32_t* e,
                const float* bx, const float* by, int n, float* pHat, float* area, float* pB) {
  if (scalarPinned() || !indexable(count)) return false;
  HWY_DYNAMIC_DISPATCH(TargetPdfs)(emitters, target, sp, e, bx, by, n, pHat, area, pB);
  return true;
}

bool targetPdfLanes(const Emitter* emitters, size_t count, TargetChannels target, const uint32_t* e, const float* bx,
                    const float* by, const float (*x)[16], const float (*nrm)[16], const float (*albedo)[16],
                    float* pHat) {
  if (scalarPinned() || !indexable(count)) return false;
  HWY_DYNAMIC_DISPATCH(TargetPdfLanes)(emitters, target, e, bx, by, x, nrm, albedo, pHat);
  return true;
}
}  // namespace restir::simd
#endif
