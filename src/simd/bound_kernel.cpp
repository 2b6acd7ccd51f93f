// The BSDF bound (estimators/bsdf_bound.h, BsdfBound::mayCountScalar) over every emitter at
// once: its operations, in its order, on a vector of emitters per step; the answer is whether
// any emitter passes, so the scalar loop's early exit changes nothing.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/bound_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "simd/kernels.h"
#include "simd/ops-inl.h"
#include "simd/targets.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

/// std::max(a, b) and std::min(a, b) as the scalar code has them: (a < b) ? b : a and
/// (b < a) ? b : a (Highway's Max and Min may differ where a value is NaN).
HWY_INLINE VF StdMax(VF a, VF b) { return hn::IfThenElse(hn::Lt(a, b), b, a); }
HWY_INLINE VF StdMin(VF a, VF b) { return hn::IfThenElse(hn::Lt(b, a), b, a); }

void BsdfMayCount(const BoundEmitters& b, const float* x, const float* nrm, float lightSide, float bsdfSide,
                  const float* pmf, bool* result) {
  const DF d;
  const DU du;
  const size_t N = hn::Lanes(d);
  const VF xv[3] = {hn::Set(d, x[0]), hn::Set(d, x[1]), hn::Set(d, x[2])};
  const VF nv[3] = {hn::Set(d, nrm[0]), hn::Set(d, nrm[1]), hn::Set(d, nrm[2])};
  const VF zero = hn::Zero(d), margin = hn::Set(d, 1e-4f), ls = hn::Set(d, lightSide), bs = hn::Set(d, bsdfSide);
  for (size_t e = 0; e < b.n; e += N) {
    // The sphere: d = centre - x, dist, slack, h_x.
    const VF dv[3] = {hn::Sub(hn::LoadU(d, b.cx + e), xv[0]), hn::Sub(hn::LoadU(d, b.cy + e), xv[1]),
                      hn::Sub(hn::LoadU(d, b.cz + e), xv[2])};
    const VF dist = hn::Sqrt(Dot3(dv, dv)), r = hn::LoadU(d, b.r + e);
    const VF slack = hn::Mul(margin, hn::Add(dist, r));
    const VF hx = hn::Add(hn::Add(Dot3(nv, dv), r), slack);
    // The plane: x's signed height above it.
    const VF rel[3] = {hn::Sub(xv[0], hn::LoadU(d, b.px + e)), hn::Sub(xv[1], hn::LoadU(d, b.py + e)),
                       hn::Sub(xv[2], hn::LoadU(d, b.pz + e))};
    const VF en[3] = {hn::LoadU(d, b.nx + e), hn::LoadU(d, b.ny + e), hn::LoadU(d, b.nz + e)};
    const VF plane = Dot3(en, rel);
    // The culls: below the horizon, behind a one-sided emitter; the emitters past n.
    const MF oneSided = hn::RebindMask(d, hn::Ne(hn::LoadU(du, b.oneSided + e), hn::Zero(du)));
    MF may = hn::And(hn::Not(hn::Le(hx, zero)), hn::Not(hn::And(oneSided, hn::Lt(plane, hn::Neg(slack)))));
    may = hn::And(may, hn::FirstN(d, b.n - e));
    // The bound: lightSide pmf d_min^4 < bsdfSide A min(d_min, h_x) min(d_min, h).
    const VF h = hn::Add(hn::Abs(plane), slack);
    const VF dMin = StdMax(StdMax(zero, hn::Sub(hn::Sub(dist, r), slack)), h);
    const VF d2 = hn::Mul(dMin, dMin);
    const VF lhs = hn::Mul(hn::Mul(hn::Mul(ls, hn::LoadU(d, pmf + e)), d2), d2);
    const VF rhs = hn::Mul(hn::Mul(hn::Mul(bs, hn::LoadU(d, b.area + e)), StdMin(dMin, hx)), StdMin(dMin, h));
    if (!hn::AllFalse(d, hn::And(may, hn::Lt(lhs, rhs)))) {
      *result = true;
      return;
    }
  }
  *result = false;
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(BsdfMayCount);

bool bsdfMayCount(const BoundEmitters& b, const float* x, const float* nrm, float lightSide, float bsdfSide,
                  const float* pmf, bool* result) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(BsdfMayCount)(b, x, nrm, lightSide, bsdfSide, pmf, result);
  return true;
}
}  // namespace restir::simd
#endif
