// The target function's SIMD pieces shared by the kernels that evaluate it (target_kernel.cpp,
// pairwise_kernel.cpp): the lanes' emitter records transposed to one vector per field, and
// pHat = score(f_r L_e G) (its luminance or its norm) of the lanes' samples
// (estimators/resampling.h targetPdf), compiled once per target (the per-target include guard
// of Highway's -inl.h headers).
// Included after simd/ops-inl.h, from kernel files only.
#if defined(RESTIR_SIMD_TARGET_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef RESTIR_SIMD_TARGET_INL_H_
#undef RESTIR_SIMD_TARGET_INL_H_
#else
#define RESTIR_SIMD_TARGET_INL_H_
#endif

#include <hwy/highway.h>

#include "core/math.h"
#include "lights/emitters.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

/// The 16 fields (p0, e1, e2, n, Le, signed area) of the emitter records emitters[e[l]], one
/// vector each, lane l from record e[l].
template <class D = DF>
HWY_INLINE void LoadRecords(const Emitter* emitters, const uint32_t* e, hn::Vec<D>* f) {
  const float* base = reinterpret_cast<const float*>(emitters);
  if constexpr (hn::MaxLanes(D()) == 16) {
    // A record is one vector: 16 loads and a 16 x 16 transpose.
    LoadRows16Transposed(
        D(), [&](size_t l) { return base + size_t(e[l]) * 16; }, f);
  } else {
    for (int q = 0; q < 4; ++q)
      LoadQuadsTransposed([&](size_t l) { return base + size_t(e[l]) * 16 + size_t(4 * q); }, f + 4 * q);
  }
}

/// The vector d from receivers at x to the lanes' samples (emitter fields f, barycentrics
/// (bx, by)): Emitter::point(b) - x; returns its squared length.
HWY_INLINE VF ToSample(const VF* f, VF bx, VF by, const VF* x, VF* d3) {
  d3[0] = hn::Sub(hn::Add(hn::Add(f[0], hn::Mul(f[3], bx)), hn::Mul(f[6], by)), x[0]);
  d3[1] = hn::Sub(hn::Add(hn::Add(f[1], hn::Mul(f[4], bx)), hn::Mul(f[7], by)), x[1]);
  d3[2] = hn::Sub(hn::Add(hn::Add(f[2], hn::Mul(f[5], bx)), hn::Mul(f[8], by)), x[2]);
  return hn::Add(hn::Add(hn::Mul(d3[0], d3[0]), hn::Mul(d3[1], d3[1])), hn::Mul(d3[2], d3[2]));
}

/// pi^-1 c_x c_y / |d|^4 for cosines c scaled by |d| (unshadowedContribution's factor).
HWY_INLINE VF GeometryFactor(VF cosX, VF cosY, VF invDist2) {
  return hn::Mul(hn::Mul(hn::Mul(hn::Mul(hn::Set(DF(), kInvPi), cosX), cosY), invDist2), invDist2);
}

/// p_B of the lanes' samples, the cosine lobe's density in area measure (cosineLobeDensity,
/// estimators/resampling.h), from ToSample's dist2 and the two cosines scaled by |d|:
/// cos_x / pi |cos_y| / d^2 where cos_x > 0 and d^2 > 0, else 0.
HWY_INLINE VF LobeDensity(VF dist2, VF invDist2, VF cosX, VF absCosY) {
  const VF zero = hn::Zero(DF());
  return hn::IfThenElseZero(hn::And(hn::Gt(cosX, zero), hn::Gt(dist2, zero)), GeometryFactor(cosX, absCosY, invDist2));
}

/// pHat of the lanes' samples: emitter fields f (LoadRecords), barycentrics (bx, by), receivers
/// at x with normals nx and albedos a; and the emitters' areas, and with kLobe their p_B
/// (LobeDensity). targetColumn's operations (resampling.cpp), in its order.
template <bool kLobe = false, TargetChannels kTarget = TargetChannels::Luminance>
HWY_INLINE VF TargetOfFields(const VF* f, VF bx, VF by, const VF* x, const VF* nx, const VF* a, VF& area,
                             VF* pB = nullptr) {
  const DF d;
  const VF zero = hn::Zero(d);
  VF dv[3];
  const VF dist2 = ToSample(f, bx, by, x, dv);
  const VF invDist2 = hn::Div(hn::Set(d, 1.0f), dist2);
  const VF cosX = Dot3(nx, dv);  // cosines scaled by |d|
  VF cosY = hn::Neg(Dot3(f + 9, dv));
  if constexpr (kLobe) *pB = LobeDensity(dist2, invDist2, cosX, hn::Abs(cosY));
  cosY = hn::IfThenElse(hn::Lt(f[15], zero), hn::Abs(cosY), cosY);
  const VF s = GeometryFactor(cosX, cosY, invDist2);
  // The contribution's channels, scored (targetScore, estimators/resampling.h).
  const VF c[3] = {hn::Mul(hn::Mul(a[0], f[12]), s), hn::Mul(hn::Mul(a[1], f[13]), s),
                   hn::Mul(hn::Mul(a[2], f[14]), s)};
  VF score;
  if constexpr (kTarget == TargetChannels::Norm)
    score = hn::Sqrt(hn::Add(hn::Add(hn::Mul(c[0], c[0]), hn::Mul(c[1], c[1])), hn::Mul(c[2], c[2])));
  else
    score = hn::Add(hn::Add(hn::Mul(hn::Set(d, 0.2126f), c[0]), hn::Mul(hn::Set(d, 0.7152f), c[1])),
                    hn::Mul(hn::Set(d, 0.0722f), c[2]));
  const MF none = hn::Or(hn::Not(hn::Gt(dist2, zero)), hn::Or(hn::Le(cosX, zero), hn::Le(cosY, zero)));
  area = hn::Abs(f[15]);
  return hn::IfThenZeroElse(none, score);
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // RESTIR_SIMD_TARGET_INL_H_
