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

/// The low 64 bits of aL * b, aL the low 32 bits of a, lane by lane (Highway has no 64-bit
/// multiply on every target): aL bL + ((aL bH) << 32). It is a * b where a < 2^32.
template <class D64>
HWY_INLINE hn::Vec<D64> MulLo64By32(D64 d, hn::Vec<D64> a, hn::Vec<D64> b) {
  const hn::Repartition<uint32_t, D64> d32;
  const auto lo = hn::MulEven(hn::BitCast(d32, a), hn::BitCast(d32, b));
  const auto aLbH = hn::MulEven(hn::BitCast(d32, a), hn::BitCast(d32, hn::ShiftRight<32>(b)));
  return hn::Add(lo, hn::ShiftLeft<32>(aLbH));
}

/// The low 64 bits of a * b, lane by lane: aL bL + ((aH bL + aL bH) << 32).
template <class D64>
HWY_INLINE hn::Vec<D64> MulLo64(D64 d, hn::Vec<D64> a, hn::Vec<D64> b) {
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
  // AVX-512DQ, part of Highway's AVX3 target, has the multiply itself.
  if constexpr (hn::MaxLanes(D64()) == 8) return hn::Vec<D64>{_mm512_mullo_epi64(a.raw, b.raw)};
#endif
  // The cross terms summed before their one shift (the same bits: the sum is mod 2^64).
  const hn::Repartition<uint32_t, D64> d32;
  const auto lo = hn::MulEven(hn::BitCast(d32, a), hn::BitCast(d32, b));
  const auto aLbH = hn::MulEven(hn::BitCast(d32, a), hn::BitCast(d32, hn::ShiftRight<32>(b)));
  const auto aHbL = hn::MulEven(hn::BitCast(d32, hn::ShiftRight<32>(a)), hn::BitCast(d32, b));
  return hn::Add(lo, hn::ShiftLeft<32>(hn::Add(aLbH, aHbL)));
}

/// mix64 (core/rng.h) lane by lane.
template <class D64>
HWY_INLINE hn::Vec<D64> Mix64(D64 d, hn::Vec<D64> z) {
  z = hn::Add(z, hn::Set(d, 0x9e3779b97f4a7c15ull));
  z = MulLo64(d, hn::Xor(z, hn::ShiftRight<30>(z)), hn::Set(d, 0xbf58476d1ce4e5b9ull));
  z = MulLo64(d, hn::Xor(z, hn::ShiftRight<27>(z)), hn::Set(d, 0x94d049bb133111ebull));
  return hn::Xor(z, hn::ShiftRight<31>(z));
}

/// Quads of 4 floats at row(l) for the vector's lanes l, transposed: lane l of q[f] is
/// row(l)[f]. Values are moved, never computed. Each 128-bit block b of a vector is assembled
/// from the rows 4b..4b+3 and transposed in place (4 x 4), so one form serves 4, 8 and 16 lanes.
/// `row` computes each address where it is loaded (no array of pointers to spill).
template <class Row>
HWY_INLINE void LoadQuadsTransposed(const Row& row, VF* q) {
  const DF d;
  const hn::Repartition<uint64_t, DF> d64;
  constexpr size_t kBlocks = hn::MaxLanes(DF()) / 4;
  static_assert(kBlocks == 1 || kBlocks == 2 || kBlocks == 4, "vectors of 4, 8 or 16 floats");
  VF v[4];
  for (int j = 0; j < 4; ++j) {
    if constexpr (kBlocks == 1) {
      v[j] = hn::LoadU(d, row(j));
    } else if constexpr (kBlocks == 2) {
      v[j] = hn::OddEvenBlocks(hn::LoadDup128(d, row(4 + j)), hn::LoadDup128(d, row(j)));
    } else {
      const VF lo = hn::OddEvenBlocks(hn::LoadDup128(d, row(4 + j)), hn::LoadDup128(d, row(j)));
      const VF hi = hn::OddEvenBlocks(hn::LoadDup128(d, row(12 + j)), hn::LoadDup128(d, row(8 + j)));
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

/// Rows of 16 floats at row(l), l < 16, transposed: lane l of out[f] is row(l)[f], for vectors
/// of 16 lanes (D a 16-lane tag). Each row is one load; two rounds of interleaves transpose the
/// 4 x 4 blocks in place, then block moves put block k of every row where it belongs.
template <class D, class Row>
HWY_INLINE void LoadRows16Transposed(D d, const Row& row, hn::Vec<D>* out) {
  static_assert(hn::MaxLanes(D()) == 16, "16 lanes");
  using V = hn::Vec<D>;
  const hn::Repartition<uint64_t, D> d64;
  V r[16], u[16];
  for (int i = 0; i < 16; ++i) r[i] = hn::LoadU(d, row(size_t(i)));
  for (int i = 0; i < 16; i += 4) {
    const V t0 = hn::InterleaveLower(d, r[i], r[i + 1]), t1 = hn::InterleaveLower(d, r[i + 2], r[i + 3]);
    const V t2 = hn::InterleaveUpper(d, r[i], r[i + 1]), t3 = hn::InterleaveUpper(d, r[i + 2], r[i + 3]);
    u[i] = hn::BitCast(d, hn::InterleaveLower(d64, hn::BitCast(d64, t0), hn::BitCast(d64, t1)));
    u[i + 1] = hn::BitCast(d, hn::InterleaveUpper(d64, hn::BitCast(d64, t0), hn::BitCast(d64, t1)));
    u[i + 2] = hn::BitCast(d, hn::InterleaveLower(d64, hn::BitCast(d64, t2), hn::BitCast(d64, t3)));
    u[i + 3] = hn::BitCast(d, hn::InterleaveUpper(d64, hn::BitCast(d64, t2), hn::BitCast(d64, t3)));
  }
  // u[4q + m], block k: column 4k + m of rows 4q..4q+3.
  for (int m = 0; m < 4; ++m) {
    const V a = u[m], b = u[4 + m], c = u[8 + m], e = u[12 + m];
    const V ab02 = hn::OddEvenBlocks(hn::SwapAdjacentBlocks(b), a);  // a0 b0 a2 b2
    const V ce02 = hn::OddEvenBlocks(hn::SwapAdjacentBlocks(e), c);
    const V ab13 = hn::OddEvenBlocks(b, hn::SwapAdjacentBlocks(a));  // a1 b1 a3 b3
    const V ce13 = hn::OddEvenBlocks(e, hn::SwapAdjacentBlocks(c));
    out[m] = hn::ConcatLowerLower(d, ce02, ab02);
    out[8 + m] = hn::ConcatUpperUpper(d, ce02, ab02);
    out[4 + m] = hn::ConcatLowerLower(d, ce13, ab13);
    out[12 + m] = hn::ConcatUpperUpper(d, ce13, ab13);
  }
}

/// a . b of 3-vectors in lanes, as dot(): (a0 b0 + a1 b1) + a2 b2.
HWY_INLINE VF Dot3(const VF* a, const VF* b) {
  return hn::Add(hn::Add(hn::Mul(a[0], b[0]), hn::Mul(a[1], b[1])), hn::Mul(a[2], b[2]));
}

/// The lanes of a vector where a domain takes a sample (LaneWeightContext::target's test): use
/// and sample both set, and M > 0, from the vector's lanes at use, sample and M.
HWY_INLINE MF TakesSample(const uint32_t* use, const uint32_t* sample, const float* M) {
  const DU du;
  const VU both = hn::And(hn::LoadU(du, use), hn::LoadU(du, sample));
  return hn::And(hn::RebindMask(DF(), hn::Ne(both, hn::Zero(du))), hn::Gt(hn::LoadU(DF(), M), hn::Zero(DF())));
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
