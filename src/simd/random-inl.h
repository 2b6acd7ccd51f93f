// The random streams' SIMD pieces shared by the kernels that draw from them (stream_kernel.cpp,
// combine_kernel.cpp): Sampler::hash (core/rng.h) lane by lane and the uniform numbers of a
// hash, compiled once per target (the per-target include guard of Highway's -inl.h headers).
// Included after simd/ops-inl.h, from kernel files only.
#if defined(RESTIR_SIMD_RANDOM_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef RESTIR_SIMD_RANDOM_INL_H_
#undef RESTIR_SIMD_RANDOM_INL_H_
#else
#define RESTIR_SIMD_RANDOM_INL_H_
#endif

#include <hwy/highway.h>

#include "core/rng.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

/// Sampler::hash(key, dim) lane by lane, dim already zero-extended to 64 bits.
template <class D64>
HWY_INLINE hn::Vec<D64> Hash(D64 d, hn::Vec<D64> key, hn::Vec<D64> dim) {
  return Mix64(d, hn::Xor(key, MulLo64By32(d, dim, hn::Set(d, Sampler::kDimStep))));
}

/// The 24-bit integers of Sampler::first(h) (the high 24 of the upper 56 bits) and second(h)
/// (the low 24), in 32-bit lanes, as many as D64 has.
template <class D64>
HWY_INLINE hn::Vec<hn::Rebind<uint32_t, D64>> First24(D64, hn::Vec<D64> h) {
  return hn::TruncateTo(hn::Rebind<uint32_t, D64>(), hn::ShiftRight<40>(h));
}
template <class D64>
HWY_INLINE hn::Vec<hn::Rebind<uint32_t, D64>> Second24(D64 d, hn::Vec<D64> h) {
  return hn::TruncateTo(hn::Rebind<uint32_t, D64>(), hn::And(hn::ShiftRight<8>(h), hn::Set(d, 0xffffffull)));
}

/// A 24-bit integer as the float in [0, 1) it stands for (exactly).
template <class DF32>
HWY_INLINE hn::Vec<DF32> Unit24(DF32 d, hn::Vec<hn::RebindToUnsigned<DF32>> v) {
  return hn::Mul(hn::ConvertTo(d, hn::BitCast(hn::RebindToSigned<DF32>(), v)), hn::Set(d, 0x1p-24f));
}

/// The hashes Sampler::hash(key[l], dim[l]) of the lanes of one vector of DF: the lower half of
/// its lanes in hLo, the upper half in hHi.
using VU64 = hn::Vec<hn::Repartition<uint64_t, DU>>;
HWY_INLINE void LaneHashes(VU dim, const uint64_t* key, VU64& hLo, VU64& hHi) {
  const hn::Repartition<uint64_t, DU> d64;
  const hn::Half<DU> dh;
  hLo = Hash(d64, hn::LoadU(d64, key), hn::PromoteTo(d64, hn::LowerHalf(dh, dim)));
  hHi = Hash(d64, hn::LoadU(d64, key + hn::Lanes(d64)), hn::PromoteTo(d64, hn::UpperHalf(dh, dim)));
}

/// Sampler::first(h) and second(h), floats in [0, 1), of the hashes h of the dimensions dim of
/// the streams key: dim and key for the lanes of one vector of DF.
HWY_INLINE void LaneNumbers(VU dim, const uint64_t* key, VF& a, VF& b) {
  const DF d;
  const DU du;
  const hn::Repartition<uint64_t, DU> d64;
  VU64 hLo, hHi;
  LaneHashes(dim, key, hLo, hHi);
  a = Unit24(d, hn::Combine(du, First24(d64, hHi), First24(d64, hLo)));
  b = Unit24(d, hn::Combine(du, Second24(d64, hHi), Second24(d64, hLo)));
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // RESTIR_SIMD_RANDOM_INL_H_
