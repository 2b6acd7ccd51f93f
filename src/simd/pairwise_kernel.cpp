// Pairwise MIS weights in lanes (estimators/reuse_pairwise.cpp pairwiseLanes) in one pass: the
// slots' weights of each vector of lanes, with the canonical sample's emitter records loaded and
// transposed once for all the neighbours' domains it is evaluated at. pairwiseLanes' operations,
// in its order, so every weight is the same, bit for bit.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/pairwise_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "estimators/resampling.h"
#include "simd/kernels.h"
#include "simd/ops-inl.h"
#include "simd/target-inl.h"
#include "simd/targets.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

/// The lanes where slot `dj` takes a sample: in use, with M > 0, and the sample there
/// (LaneWeightContext::target's test, targetLanesOn).
HWY_INLINE MF Takes(const CombineLanes::Slot& dj, const uint32_t* sample, size_t l0) {
  const DU du;
  const VU both = hn::And(hn::LoadU(du, dj.use + l0), hn::LoadU(du, sample + l0));
  return hn::And(hn::RebindMask(DF(), hn::Ne(both, hn::Zero(du))), hn::Gt(hn::LoadU(DF(), dj.M + l0), hn::Zero(DF())));
}

uint64_t PairwiseLanes(const Emitter* emitters, const CombineLanes& in, const float* count, const float (*pHatQ)[16],
                       const uint32_t (*sample)[16], float (*m)[16]) {
  const DF d;
  const DU du;
  const VF zero = hn::Zero(d), one = hn::Set(d, 1.0f);
  const CombineLanes::Slot& s0 = in.slot[0];
  uint64_t evals = 0;
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d)) {
    const VF n = hn::LoadU(d, count + l0), k = hn::Sub(n, one), M0 = hn::LoadU(d, s0.M + l0);
    const MF single = hn::Eq(n, one);
    // c = M_0 / k pHat_0(y_i) of slot i's sample (pHat_0 = pHat_q).
    auto c = [&](int i) {
      return hn::Mul(hn::Div(M0, k), hn::IfThenElseZero(Takes(s0, sample[i], l0), hn::LoadU(d, pHatQ[i] + l0)));
    };
    // 1. Each other slot's own sample: m_i = a_i / (a_i + c) / k, a_i = M_i pHat_i(y_i).
    for (int i = 1; i < in.slots; ++i) {
      const CombineLanes::Slot& si = in.slot[i];
      const VF a =
          hn::Mul(hn::LoadU(d, si.M + l0), hn::IfThenElseZero(Takes(si, sample[i], l0), hn::LoadU(d, si.pHat + l0)));
      const VF s = hn::Add(a, c(i));
      const VF w = hn::IfThenElseZero(hn::Gt(s, zero), hn::Div(hn::Div(a, s), k));
      hn::StoreU(hn::IfThenElse(single, one, w), d, m[i] + l0);
    }
    // 2. The canonical sample against every other slot's domain, in slot order:
    //    m_0 = sum_j c / (a_j + c) / k, its records loaded once (emitter 0 where it has no sample).
    const VF c0 = c(0);
    HWY_ALIGN uint32_t e[16];
    const VU has = hn::LoadU(du, sample[0] + l0);
    hn::Store(hn::IfThenElseZero(hn::Ne(has, hn::Zero(du)), hn::LoadU(du, s0.emitter + l0)), du, e);
    VF f[16];
    LoadRecords(emitters, e, f);
    const VF bx = hn::LoadU(d, s0.bx + l0), by = hn::LoadU(d, s0.by + l0);
    VF sum = zero;
    for (int j = 1; j < in.slots; ++j) {
      const CombineLanes::Slot& sj = in.slot[j];
      const MF on = Takes(sj, sample[0], l0);
      const VF x[3] = {hn::LoadU(d, sj.x[0] + l0), hn::LoadU(d, sj.x[1] + l0), hn::LoadU(d, sj.x[2] + l0)};
      const VF nx[3] = {hn::LoadU(d, sj.n[0] + l0), hn::LoadU(d, sj.n[1] + l0), hn::LoadU(d, sj.n[2] + l0)};
      const VF a[3] = {hn::LoadU(d, sj.albedo[0] + l0), hn::LoadU(d, sj.albedo[1] + l0),
                       hn::LoadU(d, sj.albedo[2] + l0)};
      VF area;
      const VF t = hn::IfThenElseZero(on, TargetOfFields(f, bx, by, x, nx, a, area));
      evals += hn::CountTrue(d, on);
      const VF s = hn::Add(hn::Mul(hn::LoadU(d, sj.M + l0), t), c0);
      const MF use = hn::RebindMask(d, hn::Ne(hn::LoadU(du, sj.use + l0), hn::Zero(du)));
      sum = hn::Add(sum, hn::IfThenElseZero(hn::And(use, hn::Gt(s, zero)), hn::Div(c0, s)));
    }
    hn::StoreU(hn::IfThenElse(single, one, hn::Div(sum, k)), d, m[0] + l0);
  }
  return evals;
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(PairwiseLanes);

bool pairwiseLanes(const Emitter* emitters, const CombineLanes& in, const float* count, const float (*pHatQ)[16],
                   const uint32_t (*sample)[16], float (*m)[16], uint64_t* evals) {
  if (scalarPinned()) return false;
  *evals = HWY_DYNAMIC_DISPATCH(PairwiseLanes)(emitters, in, count, pHatQ, sample, m);
  return true;
}
}  // namespace restir::simd
#endif
