// The influence-box source (lights/bvh_source.h): the boxes of a cached cell that contain a
// point, and uniform draws from the list of relevant emitters with their exact pmfs; the block
// draws of the index maps (core/sampling.h: UniformIndex, AliasTable).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/bvh_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <cstring>

#include "core/sampling.h"
#include "simd/kernels.h"
#include "simd/ops-inl.h"
#include "simd/targets.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

void BoxesContaining(const float* bounds, size_t stride, const uint32_t* ids, uint32_t n, const float* x, uint32_t* out,
                     uint32_t* count) {
  const DF d;
  const DU du;
  const size_t N = hn::Lanes(d);
  const VF p[3] = {hn::Set(d, x[0]), hn::Set(d, x[1]), hn::Set(d, x[2])};
  const VU lane = hn::Iota(du, 0u), vN = hn::Set(du, n);
  uint32_t got = 0;
  for (size_t i = 0; i < n; i += N) {
    // Box::contains: x >= lo and x <= hi on every axis (ordered comparisons); the bounds rows
    // are padded to the stride, the ids of the last vector are not.
    MF in = hn::RebindMask(d, hn::Lt(hn::Add(lane, hn::Set(du, uint32_t(i))), vN));
    for (int a = 0; a < 3; ++a)
      in = hn::And(in, hn::And(hn::Ge(p[a], hn::LoadU(d, bounds + a * stride + i)),
                               hn::Le(p[a], hn::LoadU(d, bounds + (3 + a) * stride + i))));
    // The few boxes that pass, in order, by their mask bits (cheaper than a compress where
    // most lanes fail, and the same on every target).
    for (uint32_t bits = BitsOf(in); bits != 0; bits &= bits - 1) out[got++] = ids[i + size_t(__builtin_ctz(bits))];
  }
  *count = got;
}

/// Runs vector(u, index, pmf) over u[0..n) one vector at a time, the last, partial vector
/// through buffers (its missing numbers 0, which every draw maps to a valid index).
template <class Vector>
HWY_INLINE void ForEachVector(const float* u, int n, uint32_t* index, float* pmf, const Vector& vector) {
  const size_t N = hn::Lanes(DF());
  size_t j = 0;
  for (; j + N <= size_t(n); j += N) vector(u + j, index + j, pmf + j);
  if (j == size_t(n)) return;
  const size_t rest = size_t(n) - j;
  HWY_ALIGN float uj[16] = {}, pj[16];
  HWY_ALIGN uint32_t e[16];
  std::memcpy(uj, u + j, rest * sizeof(float));
  vector(uj, e, pj);
  std::memcpy(index + j, e, rest * sizeof(uint32_t));
  std::memcpy(pmf + j, pj, rest * sizeof(float));
}

/// uniformIndexOf (core/sampling.h) of one vector: min(floor(u count), count - 1), the product
/// in doubles (exact).
HWY_INLINE VI UniformIndexVector(const float* u, double count) {
  const DF d;
  const DI di;
  const hn::Half<DF> dh;
  const hn::Half<DI> dhi;
  const hn::Rebind<double, hn::Half<DF>> dd;
  const VF v = hn::LoadU(d, u);
  const auto n = hn::Set(dd, count);
  const auto lo = hn::DemoteTo(dhi, hn::Mul(hn::PromoteTo(dd, hn::LowerHalf(dh, v)), n));
  const auto hi = hn::DemoteTo(dhi, hn::Mul(hn::PromoteTo(dd, hn::UpperHalf(dh, v)), n));
  return hn::Min(hn::Combine(di, hi, lo), hn::Set(di, int32_t(count) - 1));
}

/// The widths of one vector's indices i of a list of n (ListIndex::pmf): wide where
/// (i s) mod n < r, formed in doubles as i s - n floor((i s + 1/2) / n), exact: i s < 2^48, and
/// (i s + 1/2) / n lies at least 1/(2n) >= 2^-25 from an integer, far beyond the error of the
/// product with a rounded 1/n (at most 2^-28 below 2^24).
struct ListWidths {
  double n, invN, r, s, pNarrow, pWide;
  /// From ListIndex's n (count), r, s and its two pmfs.
  static ListWidths of(uint32_t count, uint32_t r, uint32_t s, float pNarrow, float pWide) {
    return {double(count), 1.0 / double(count), double(r), double(s), double(pNarrow), double(pWide)};
  }
};
template <class DD, class VD>
HWY_INLINE VD ListPmfHalf(DD dd, VD i, const ListWidths& w) {
  const VD x = hn::Mul(i, hn::Set(dd, w.s));
  const VD quot = hn::Floor(hn::Mul(hn::Add(x, hn::Set(dd, 0.5)), hn::Set(dd, w.invN)));
  const VD rest = hn::NegMulAdd(quot, hn::Set(dd, w.n), x);
  return hn::IfThenElse(hn::Lt(rest, hn::Set(dd, w.r)), hn::Set(dd, w.pWide), hn::Set(dd, w.pNarrow));
}

/// ListIndex::pmf of one vector of indices i < w.n (ListPmfHalf on each half).
HWY_INLINE VF ListPmfVector(VI i, const ListWidths& w) {
  const hn::Half<DF> dh;
  const hn::Half<DI> dhi;
  const hn::Rebind<double, hn::Half<DF>> dd;
  const auto pLo = hn::DemoteTo(dh, ListPmfHalf(dd, hn::PromoteTo(dd, hn::LowerHalf(dhi, i)), w));
  const auto pHi = hn::DemoteTo(dh, ListPmfHalf(dd, hn::PromoteTo(dd, hn::UpperHalf(dhi, i)), w));
  return hn::Combine(DF(), pHi, pLo);
}

void DrawFromList(const uint32_t* list, uint32_t count, uint32_t r, uint32_t s, float pNarrow, float pWide,
                  const float* u, int n, uint32_t* emitter, float* pmf) {
  const ListWidths w = ListWidths::of(count, r, s, pNarrow, pWide);
  const int32_t* words = reinterpret_cast<const int32_t*>(list);
  ForEachVector(u, n, emitter, pmf, [&](const float* uj, uint32_t* ej, float* pj) {
    // The index in the list, the list gathered, each index's pmf.
    const VI i = UniformIndexVector(uj, w.n);
    hn::StoreU(hn::BitCast(DU(), hn::GatherIndex(DI(), words, i)), DU(), ej);
    hn::StoreU(ListPmfVector(i, w), DF(), pj);
  });
}

/// The lanes i of a table of at most two vectors (t0, t1): a lookup in registers.
template <class D, class V = hn::Vec<D>>
HWY_INLINE V LookUp2(D d, V t0, V t1, VI i) {
  const VI lane = hn::And(i, hn::Set(DI(), int32_t(hn::Lanes(d)) - 1));
  const auto second = hn::RebindMask(d, hn::Gt(i, hn::Set(DI(), int32_t(hn::Lanes(d)) - 1)));  // i >= N
  return hn::IfThenElse(second, hn::TableLookupLanes(t1, hn::IndicesFromVec(d, lane)),
                        hn::TableLookupLanes(t0, hn::IndicesFromVec(d, lane)));
}

void ShortList(const uint32_t* list, uint32_t count, int fromAll, uint32_t all, const float* table, uint32_t tableSize,
               const float* u, int n, uint32_t* emitter, float* pmf) {
  const DF d;
  const DI di;
  const size_t N = hn::Lanes(d);
  const double c = double(count), cAll = double(all);
  const int32_t* words = reinterpret_cast<const int32_t*>(list);
  // Tables of at most two vectors in registers (their arrays padded: the contract), longer
  // ones gathered.
  const bool shortList = count <= 2 * N, shortTable = tableSize <= 2 * N;
  const VI l0 = shortList ? hn::LoadU(di, words) : hn::Zero(di), l1 = shortList ? hn::LoadU(di, words + N) : l0;
  const VF t0 = shortTable ? hn::LoadU(d, table) : hn::Zero(d), t1 = shortTable ? hn::LoadU(d, table + N) : t0;
  const VI lane = hn::Iota(di, 0);
  size_t j = 0;  // the vector's first draw
  ForEachVector(u, n, emitter, pmf, [&](const float* uj, uint32_t* ej, float* pj) {
    // Draws j + lane < fromAll: i itself, uniform over all; the others: list entry i.
    const auto fromAllLanes = hn::Lt(hn::Add(lane, hn::Set(di, int32_t(j))), hn::Set(di, fromAll));
    VI e = hn::Zero(di);
    if (int(j + N) > fromAll) {
      const VI i = UniformIndexVector(uj, count > 0 ? c : 1.0);
      e = shortList ? LookUp2(di, l0, l1, i) : hn::GatherIndex(di, words, hn::IfThenZeroElse(fromAllLanes, i));
    }
    if (int(j) < fromAll) e = hn::IfThenElse(fromAllLanes, UniformIndexVector(uj, cAll), e);
    hn::StoreU(hn::BitCast(DU(), e), DU(), ej);
    hn::StoreU(shortTable ? LookUp2(d, t0, t1, e) : hn::GatherIndex(d, table, e), d, pj);
    j += N;
  });
}

/// UniformIndex::pmf of one vector of indices i: pWide where bit i of the wide bits is set, else
/// pNarrow.
HWY_INLINE VF UniformPmfVector(const int32_t* words, VI i, float pNarrow, float pWide) {
  const DF d;
  const DI di;
  const DU du;
  const VU word = hn::BitCast(du, hn::GatherIndex(di, words, hn::ShiftRight<5>(i)));
  const VU bit = hn::And(hn::Shr(word, hn::BitCast(du, hn::And(i, hn::Set(di, 31)))), hn::Set(du, 1));
  return hn::IfThenElse(hn::RebindMask(d, hn::Ne(bit, hn::Zero(du))), hn::Set(d, pWide), hn::Set(d, pNarrow));
}

void UniformIndices(uint32_t count, uint32_t r, uint32_t s, float pNarrow, float pWide, const float* u, int n,
                    uint32_t* index, float* pmf) {
  const ListWidths w = ListWidths::of(count, r, s, pNarrow, pWide);
  ForEachVector(u, n, index, pmf, [&](const float* uj, uint32_t* ij, float* pj) {
    const VI i = UniformIndexVector(uj, w.n);
    hn::StoreU(hn::BitCast(DU(), i), DU(), ij);
    hn::StoreU(ListPmfVector(i, w), DF(), pj);
  });
}

void UniformPmfs(const uint32_t* wideBits, float pNarrow, float pWide, const uint32_t* index, int n, float* pmf) {
  const DF d;
  const DU du;
  const size_t N = hn::Lanes(d);
  const int32_t* words = reinterpret_cast<const int32_t*>(wideBits);
  HWY_ALIGN uint32_t ij[16] = {};
  HWY_ALIGN float pj[16];
  for (size_t j = 0; j < size_t(n); j += N) {
    // The last, partial vector through buffers (its missing indices 0, a valid index).
    const size_t m = std::min(N, size_t(n) - j);
    const uint32_t* in = index + j;
    if (m < N) {
      std::memcpy(ij, in, m * sizeof(uint32_t));
      in = ij;
    }
    const VF p = UniformPmfVector(words, hn::BitCast(DI(), hn::LoadU(du, in)), pNarrow, pWide);
    if (m == N) {
      hn::StoreU(p, d, pmf + j);
    } else {
      hn::StoreU(p, d, pj);
      std::memcpy(pmf + j, pj, m * sizeof(float));
    }
  }
}

void AliasIndices(const uint32_t* bins, const float* pmfOf, uint32_t count, const float* u, int n, uint32_t* index,
                  float* pmf) {
  const int32_t* words = reinterpret_cast<const int32_t*>(bins);
  ForEachVector(u, n, index, pmf, [&](const float* uj, uint32_t* ij, float* pj) {
    const DF d;
    const DI di;
    const DU du;
    const hn::Half<DI> dhi;
    const hn::Rebind<double, hn::Half<DF>> dd;
    // k = unitsOf(u), k count in doubles (exact, below 2^48), its bin and rest; the bin's keep
    // and alias words gathered.
    const VI k = hn::Min(hn::ConvertTo(di, hn::Mul(hn::LoadU(d, uj), hn::Set(d, 0x1p24f))), hn::Set(di, (1 << 24) - 1));
    const auto xLo = hn::Mul(hn::PromoteTo(dd, hn::LowerHalf(dhi, k)), hn::Set(dd, double(count)));
    const auto xHi = hn::Mul(hn::PromoteTo(dd, hn::UpperHalf(dhi, k)), hn::Set(dd, double(count)));
    const auto bLo = hn::Floor(hn::Mul(xLo, hn::Set(dd, 0x1p-24)));
    const auto bHi = hn::Floor(hn::Mul(xHi, hn::Set(dd, 0x1p-24)));
    const VI bin = hn::Combine(di, hn::DemoteTo(dhi, bHi), hn::DemoteTo(dhi, bLo));
    const VI rest = hn::Combine(di, hn::DemoteTo(dhi, hn::NegMulAdd(bHi, hn::Set(dd, 0x1p24), xHi)),
                                hn::DemoteTo(dhi, hn::NegMulAdd(bLo, hn::Set(dd, 0x1p24), xLo)));
    const VI twice = hn::Add(bin, bin);
    const VI keep = hn::GatherIndex(di, words, twice);
    const VI alias = hn::GatherIndex(di, words, hn::Add(twice, hn::Set(di, 1)));
    const VI e = hn::IfThenElse(hn::Lt(rest, keep), bin, alias);
    hn::StoreU(hn::BitCast(du, e), du, ij);
    hn::StoreU(hn::GatherIndex(d, pmfOf, e), d, pj);
  });
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(BoxesContaining);
HWY_EXPORT(DrawFromList);
HWY_EXPORT(ShortList);
HWY_EXPORT(UniformIndices);
HWY_EXPORT(UniformPmfs);
HWY_EXPORT(AliasIndices);

bool aliasIndices(const uint32_t* bins, const float* pmfOf, uint32_t count, const float* u, int n, uint32_t* index,
                  float* pmf) {
  if (scalarPinned() || count == 0 || count > (1u << 24)) return false;
  HWY_DYNAMIC_DISPATCH(AliasIndices)(bins, pmfOf, count, u, n, index, pmf);
  return true;
}

bool uniformIndices(const ListIndex& widths, const float* u, int n, uint32_t* index, float* pmf) {
  if (scalarPinned() || widths.size() == 0) return false;
  HWY_DYNAMIC_DISPATCH(UniformIndices)
  (widths.size(), widths.r(), widths.s(), widths.pNarrow(), widths.pWide(), u, n, index, pmf);
  return true;
}

bool uniformPmfs(const uint32_t* wideBits, float pNarrow, float pWide, const uint32_t* index, int n, float* pmf) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(UniformPmfs)(wideBits, pNarrow, pWide, index, n, pmf);
  return true;
}

bool boxesContaining(const float* bounds, size_t stride, const uint32_t* ids, uint32_t n, const float* x, uint32_t* out,
                     uint32_t* count) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(BoxesContaining)(bounds, stride, ids, n, x, out, count);
  return true;
}

bool shortList(const uint32_t* list, uint32_t count, int fromAll, uint32_t all, const float* table, uint32_t tableSize,
               const float* u, int n, uint32_t* emitter, float* pmf) {
  if (scalarPinned() || count > (1u << 24) || all > (1u << 24) || (count == 0 && fromAll < n) ||
      (all == 0 && fromAll > 0))
    return false;
  HWY_DYNAMIC_DISPATCH(ShortList)(list, count, fromAll, all, table, tableSize, u, n, emitter, pmf);
  return true;
}

bool drawFromList(const uint32_t* list, const ListIndex& index, const float* u, int n, uint32_t* emitter, float* pmf) {
  if (scalarPinned() || index.size() == 0) return false;
  HWY_DYNAMIC_DISPATCH(DrawFromList)
  (list, index.size(), index.r(), index.s(), index.pNarrow(), index.pWide(), u, n, emitter, pmf);
  return true;
}
}  // namespace restir::simd
#endif
