// The combination of reservoirs in lanes (estimators/resampling.cpp combineLanes), each step in
// one pass over every slot of a vector of lanes: the inputs (M, n, which samples count and their
// targets at the receivers, whose fields stay in registers), the pairwise MIS weights
// (reuse_pairwise.cpp pairwiseLanes: the canonical sample's emitter records loaded and
// transposed once for all the neighbours' domains), and the resampling (the keep numbers hashed
// in place). The scalar code's operations, in its order, so every value is the same, bit for
// bit.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/combine_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "estimators/resampling.h"
#include "simd/kernels.h"
#include "simd/ops-inl.h"
#include "simd/random-inl.h"
#include "simd/target-inl.h"
#include "simd/targets.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

/// The lanes where slot `dj` takes a sample: in use, with M > 0, and the sample there
/// (LaneWeightContext::target's test, targetLanesOn).
HWY_INLINE MF Takes(const CombineLanes::Slot& dj, const uint32_t* sample, size_t l0) {
  return TakesSample(dj.use + l0, sample + l0, dj.M + l0);
}

/// The lanes l < lanes of a vector starting at lane l0.
HWY_INLINE MF LanesInUse(int lanes, size_t l0) { return hn::FirstN(DF(), lanes > int(l0) ? size_t(lanes) - l0 : 0); }

template <TargetChannels kTarget>
HWY_INLINE uint64_t CombineInputsOf(const Emitter* emitters, const CombineLanes& in, float* Msum, float* count,
                                    float (*pHatQ)[16], uint32_t (*sample)[16]) {
  const DF d;
  const DU du;
  const VF zero = hn::Zero(d), one = hn::Set(d, 1.0f);
  const VU none = hn::Set(du, UINT32_MAX);
  uint64_t evals = 0;
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d)) {
    const MF lanes = LanesInUse(in.lanes, l0);
    const VF x[3] = {hn::LoadU(d, in.x[0] + l0), hn::LoadU(d, in.x[1] + l0), hn::LoadU(d, in.x[2] + l0)};
    const VF nx[3] = {hn::LoadU(d, in.n[0] + l0), hn::LoadU(d, in.n[1] + l0), hn::LoadU(d, in.n[2] + l0)};
    const VF a[3] = {hn::LoadU(d, in.albedo[0] + l0), hn::LoadU(d, in.albedo[1] + l0), hn::LoadU(d, in.albedo[2] + l0)};
    VF sumM = zero, n = zero;
    for (int i = 0; i < in.slots; ++i) {
      const CombineLanes::Slot& s = in.slot[i];
      // 1. M = sum M_i and n over the inputs in use, in slot order.
      const MF use = hn::And(lanes, hn::RebindMask(d, hn::Ne(hn::LoadU(du, s.use + l0), hn::Zero(du))));
      const VF M = hn::LoadU(d, s.M + l0), W = hn::LoadU(d, s.W + l0);
      sumM = hn::Add(sumM, hn::IfThenElseZero(use, M));
      n = hn::Add(n, hn::IfThenElseZero(use, one));
      // 2. The samples that count (a sample, and neither W nor M <= 0: a NaN counts, as in
      //    combineReservoirs' test) and their pHat_q (emitter 0 read where none counts).
      const VU emitter = hn::LoadU(du, s.emitter + l0);
      const MF counts = hn::And(hn::And(use, hn::RebindMask(d, hn::Ne(emitter, none))),
                                hn::And(hn::Not(hn::Le(W, zero)), hn::Not(hn::Le(M, zero))));
      const auto countsU = hn::RebindMask(du, counts);
      hn::StoreU(hn::IfThenElseZero(countsU, hn::Set(du, 1u)), du, sample[i] + l0);
      VF p = zero;
      if (!hn::AllFalse(d, counts)) {
        HWY_ALIGN uint32_t e[16];
        hn::Store(hn::IfThenElseZero(countsU, emitter), du, e);
        VF f[16], area;
        LoadRecords(emitters, e, f);
        p = hn::IfThenElseZero(counts, TargetOfFields<false, kTarget>(f, hn::LoadU(d, s.bx + l0),
                                                                      hn::LoadU(d, s.by + l0), x, nx, a, area));
        evals += hn::CountTrue(d, counts);
      }
      hn::StoreU(p, d, pHatQ[i] + l0);
    }
    hn::StoreU(sumM, d, Msum + l0);
    hn::StoreU(n, d, count + l0);
  }
  return evals;
}

void ResampleSlots(const CombineLanes& in, const float (*m)[16], const float (*pHatQ)[16], const uint32_t (*sample)[16],
                   float* wSum, int32_t* kept, float* pHatY) {
  const DF d;
  const DI di;
  const DU du;
  const VF zero = hn::Zero(d);
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d)) {
    const MF lanes = LanesInUse(in.lanes, l0);
    const VU dim = hn::LoadU(du, in.dim + l0);
    VU taken = hn::Zero(du);
    VF sum = zero, pY = zero;
    VI k = hn::Set(di, -1);
    for (int i = 0; i < in.slots; ++i) {
      const CombineLanes::Slot& s = in.slot[i];
      // The keep number: dimension dim + (inputs in use before this one) of the lane's stream.
      VF u, unused;
      LaneNumbers(hn::Add(dim, taken), in.key + l0, u, unused);
      const MF use = hn::And(lanes, hn::RebindMask(d, hn::Ne(hn::LoadU(du, s.use + l0), hn::Zero(du))));
      taken = hn::Add(taken, hn::IfThenElseZero(hn::RebindMask(du, use), hn::Set(du, 1u)));
      // w = m pHat W where the sample counts and pHat > 0; the running sum and the keep test.
      const VF p = hn::LoadU(d, pHatQ[i] + l0);
      const VF wi = hn::Mul(hn::Mul(hn::LoadU(d, m[i] + l0), p), hn::LoadU(d, s.W + l0));
      const MF counts =
          hn::And(hn::RebindMask(d, hn::Ne(hn::LoadU(du, sample[i] + l0), hn::Zero(du))), hn::Gt(p, zero));
      const VF w = hn::IfThenElseZero(counts, wi);
      const MF positive = hn::Gt(w, zero);
      sum = hn::Add(sum, hn::IfThenElseZero(positive, w));
      const MF keep = hn::And(positive, hn::Lt(hn::Mul(u, sum), w));
      k = hn::IfThenElse(hn::RebindMask(di, keep), hn::Set(di, i), k);
      pY = hn::IfThenElse(keep, p, pY);
    }
    hn::StoreU(sum, d, wSum + l0);
    hn::StoreU(k, di, kept + l0);
    hn::StoreU(pY, d, pHatY + l0);
  }
}

template <TargetChannels kTarget>
HWY_INLINE uint64_t PairwiseLanesOf(const Emitter* emitters, const CombineLanes& in, const float* count,
                                    const float (*pHatQ)[16], const uint32_t (*sample)[16], float (*m)[16]) {
  const DF d;
  const DU du;
  const VF zero = hn::Zero(d), one = hn::Set(d, 1.0f);
  const CombineLanes::Slot& s0 = in.slot[0];
  uint64_t evals = 0;
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d)) {
    const VF n = hn::LoadU(d, count + l0), k = hn::Sub(n, one), M0 = hn::LoadU(d, s0.M + l0);
    const MF single = hn::Eq(n, one);
    // c = M_0 / k pHat_0(y_i) of slot i's sample (pHat_0 = pHat_q).
    const VF M0k = hn::Div(M0, k);
    auto c = [&](int i) {
      return hn::Mul(M0k, hn::IfThenElseZero(Takes(s0, sample[i], l0), hn::LoadU(d, pHatQ[i] + l0)));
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
      const VF t = hn::IfThenElseZero(on, TargetOfFields<false, kTarget>(f, bx, by, x, nx, a, area));
      evals += hn::CountTrue(d, on);
      const VF s = hn::Add(hn::Mul(hn::LoadU(d, sj.M + l0), t), c0);
      const MF use = hn::RebindMask(d, hn::Ne(hn::LoadU(du, sj.use + l0), hn::Zero(du)));
      sum = hn::Add(sum, hn::IfThenElseZero(hn::And(use, hn::Gt(s, zero)), hn::Div(c0, s)));
    }
    hn::StoreU(hn::IfThenElse(single, one, hn::Div(sum, k)), d, m[0] + l0);
  }
  return evals;
}

uint64_t CombineInputs(const Emitter* emitters, TargetChannels target, const CombineLanes& in, float* Msum,
                       float* count, float (*pHatQ)[16], uint32_t (*sample)[16]) {
  return withTargetChannels(
      target, [&](auto k) { return CombineInputsOf<decltype(k)::value>(emitters, in, Msum, count, pHatQ, sample); });
}

uint64_t PairwiseLanes(const Emitter* emitters, TargetChannels target, const CombineLanes& in, const float* count,
                       const float (*pHatQ)[16], const uint32_t (*sample)[16], float (*m)[16]) {
  return withTargetChannels(
      target, [&](auto k) { return PairwiseLanesOf<decltype(k)::value>(emitters, in, count, pHatQ, sample, m); });
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(CombineInputs);
HWY_EXPORT(PairwiseLanes);
HWY_EXPORT(ResampleSlots);

bool combineInputs(const Emitter* emitters, TargetChannels target, const CombineLanes& in, float* Msum, float* count,
                   float (*pHatQ)[16], uint32_t (*sample)[16], uint64_t* evals) {
  if (scalarPinned()) return false;
  *evals = HWY_DYNAMIC_DISPATCH(CombineInputs)(emitters, target, in, Msum, count, pHatQ, sample);
  return true;
}

bool resampleSlots(const CombineLanes& in, const float (*m)[16], const float (*pHatQ)[16], const uint32_t (*sample)[16],
                   float* wSum, int32_t* kept, float* pHatY) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(ResampleSlots)(in, m, pHatQ, sample, wSum, kept, pHatY);
  return true;
}

bool pairwiseLanes(const Emitter* emitters, TargetChannels target, const CombineLanes& in, const float* count,
                   const float (*pHatQ)[16], const uint32_t (*sample)[16], float (*m)[16], uint64_t* evals) {
  if (scalarPinned()) return false;
  *evals = HWY_DYNAMIC_DISPATCH(PairwiseLanes)(emitters, target, in, count, pHatQ, sample, m);
  return true;
}
}  // namespace restir::simd
#endif
