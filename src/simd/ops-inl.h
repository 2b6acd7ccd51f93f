// Highway helpers shared by the kernels, compiled once per target (the per-target include
// guard of Highway's -inl.h headers). Included after <hwy/highway.h>, from kernel files only.
#if defined(RESTIR_SIMD_OPS_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef RESTIR_SIMD_OPS_INL_H_
#undef RESTIR_SIMD_OPS_INL_H_
#else
#define RESTIR_SIMD_OPS_INL_H_
#endif

#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

/// Vectors of at most 16 lanes: one of the renderer's 16 lanes (pixels) per vector lane, in one
/// vector (AVX-512), two (AVX2) or four (SSE4, NEON).
using DF = hn::CappedTag<float, 16>;
using DI = hn::RebindToSigned<DF>;
using DU = hn::RebindToUnsigned<DF>;
using VF = hn::Vec<DF>;
using VI = hn::Vec<DI>;
using VU = hn::Vec<DU>;
using MF = hn::Mask<DF>;

/// The low 64 bits of a * b, lane by lane (Highway has no 64-bit multiply on every target):
/// aL bL + ((aH bL + aL bH) << 32).
template <class D64>
HWY_INLINE hn::Vec<D64> MulLo64(D64 d, hn::Vec<D64> a, hn::Vec<D64> b) {
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
  // AVX-512DQ, part of Highway's AVX3 target, has the multiply itself.
  if constexpr (hn::MaxLanes(D64()) == 8) return hn::Vec<D64>{_mm512_mullo_epi64(a.raw, b.raw)};
#endif
  const hn::Repartition<uint32_t, D64> d32;
  const auto lo = hn::MulEven(hn::BitCast(d32, a), hn::BitCast(d32, b));
  const auto aHbL = hn::MulEven(hn::BitCast(d32, hn::ShiftRight<32>(a)), hn::BitCast(d32, b));
  const auto aLbH = hn::MulEven(hn::BitCast(d32, a), hn::BitCast(d32, hn::ShiftRight<32>(b)));
  return hn::Add(lo, hn::ShiftLeft<32>(hn::Add(aHbL, aLbH)));
}

/// mix64 (core/rng.h) lane by lane.
template <class D64>
HWY_INLINE hn::Vec<D64> Mix64(D64 d, hn::Vec<D64> z) {
  z = hn::Add(z, hn::Set(d, 0x9e3779b97f4a7c15ull));
  z = MulLo64(d, hn::Xor(z, hn::ShiftRight<30>(z)), hn::Set(d, 0xbf58476d1ce4e5b9ull));
  z = MulLo64(d, hn::Xor(z, hn::ShiftRight<27>(z)), hn::Set(d, 0x94d049bb133111ebull));
  return hn::Xor(z, hn::ShiftRight<31>(z));
}

/// Quads of 4 floats at rows[l] for the vector's lanes l, transposed: lane l of q[f] is
/// rows[l][f]. Values are moved, never computed. Each 128-bit block b of a vector is assembled
/// from the rows 4b..4b+3 and transposed in place (4 x 4), so one form serves 4, 8 and 16 lanes.
HWY_INLINE void LoadQuadsTransposed(const float* const* rows, VF* q) {
  const DF d;
  const hn::Repartition<uint64_t, DF> d64;
  constexpr size_t kBlocks = hn::MaxLanes(DF()) / 4;
  static_assert(kBlocks == 1 || kBlocks == 2 || kBlocks == 4, "vectors of 4, 8 or 16 floats");
  VF v[4];
  for (int j = 0; j < 4; ++j) {
    if constexpr (kBlocks == 1) {
      v[j] = hn::LoadU(d, rows[j]);
    } else if constexpr (kBlocks == 2) {
      v[j] = hn::OddEvenBlocks(hn::LoadDup128(d, rows[4 + j]), hn::LoadDup128(d, rows[j]));
    } else {
      const VF lo = hn::OddEvenBlocks(hn::LoadDup128(d, rows[4 + j]), hn::LoadDup128(d, rows[j]));
      const VF hi = hn::OddEvenBlocks(hn::LoadDup128(d, rows[12 + j]), hn::LoadDup128(d, rows[8 + j]));
      v[j] = hn::ConcatUpperLower(d, hi, lo);
    }
  }
  const VF t0 = hn::InterleaveLower(d, v[0], v[1]), t1 = hn::InterleaveLower(d, v[2], v[3]);
  const VF t2 = hn::InterleaveUpper(d, v[0], v[1]), t3 = hn::InterleaveUpper(d, v[2], v[3]);
  q[0] = hn::BitCast(d, hn::InterleaveLower(d64, hn::BitCast(d64, t0), hn::BitCast(d64, t1)));
  q[1] = hn::BitCast(d, hn::InterleaveUpper(d64, hn::BitCast(d64, t0), hn::BitCast(d64, t1)));
  q[2] = hn::BitCast(d, hn::InterleaveLower(d64, hn::BitCast(d64, t2), hn::BitCast(d64, t3)));
  q[3] = hn::BitCast(d, hn::InterleaveUpper(d64, hn::BitCast(d64, t2), hn::BitCast(d64, t3)));
}

/// a . b of 3-vectors in lanes, as dot(): (a0 b0 + a1 b1) + a2 b2.
HWY_INLINE VF Dot3(const VF* a, const VF* b) {
  return hn::Add(hn::Add(hn::Mul(a[0], b[0]), hn::Mul(a[1], b[1])), hn::Mul(a[2], b[2]));
}

/// The bits of mask m (lane i: bit i), for at most 16 lanes.
HWY_INLINE uint32_t BitsOf(MF m) {
  uint8_t bytes[8] = {};
  hn::StoreMaskBits(DF(), m, bytes);
  return uint32_t(bytes[0]) | (uint32_t(bytes[1]) << 8);
}

/// The mask of lanes i with bit l0 + i set in `bits`.
HWY_INLINE MF MaskOf(uint32_t bits, size_t l0) {
  const DU du;
  const VU bit = hn::Set(du, 1u) << hn::Iota(du, 0u);
  return hn::RebindMask(DF(), hn::Ne(hn::And(hn::Set(du, bits >> l0), bit), hn::Zero(du)));
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // RESTIR_SIMD_OPS_INL_H_
