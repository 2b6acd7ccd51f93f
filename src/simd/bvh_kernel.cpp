// The influence-box source (lights/bvh_source.h): the boxes of a cached cell that contain a
// point, and uniform draws from the list of relevant emitters.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/bvh_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <cstring>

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

/// DrawFromList of one vector of numbers u (lanes whose u is 0 draw list[0], a valid index).
HWY_INLINE void DrawVector(const int32_t* words, VF vCount, VI vLast, VF p, const float* u, uint32_t* emitter,
                           float* pmf) {
  const DF d;
  const DI di;
  // The same truncation and clamp as the scalar draw (u * count < 2^31), the list gathered.
  const VI i = hn::Min(hn::ConvertTo(di, hn::Mul(hn::LoadU(d, u), vCount)), vLast);
  hn::StoreU(hn::BitCast(DU(), hn::GatherIndex(di, words, i)), DU(), emitter);
  hn::StoreU(p, d, pmf);
}

void DrawFromList(const uint32_t* list, uint32_t count, float p, const float* u, int n, uint32_t* emitter, float* pmf) {
  const DF d;
  const DI di;
  const size_t N = hn::Lanes(d);
  const VF vCount = hn::Set(d, float(count)), vP = hn::Set(d, p);
  const VI vLast = hn::Set(di, int32_t(count - 1));
  const int32_t* words = reinterpret_cast<const int32_t*>(list);
  size_t j = 0;
  for (; j + N <= size_t(n); j += N) DrawVector(words, vCount, vLast, vP, u + j, emitter + j, pmf + j);
  if (j == size_t(n)) return;
  // The last, partial vector through buffers.
  const size_t rest = size_t(n) - j;
  HWY_ALIGN float uj[16] = {}, pj[16];
  HWY_ALIGN uint32_t e[16];
  std::memcpy(uj, u + j, rest * sizeof(float));
  DrawVector(words, vCount, vLast, vP, uj, e, pj);
  std::memcpy(emitter + j, e, rest * sizeof(uint32_t));
  std::fill_n(pmf + j, rest, p);
}

/// UniformIndices of one vector of numbers u.
HWY_INLINE void UniformVector(const int32_t* words, double count, VI vLast, VF pNarrow, VF pWide, const float* u,
                              uint32_t* index, float* pmf) {
  const DF d;
  const DI di;
  const DU du;
  const hn::Half<DF> dh;
  const hn::Rebind<double, hn::Half<DF>> dd;
  const hn::Rebind<int32_t, hn::Half<DF>> dhi;
  // floor(u count) in doubles (exact), as the scalar draw; then the clamp.
  const VF v = hn::LoadU(d, u);
  const auto n = hn::Set(dd, count);
  const auto lo = hn::DemoteTo(dhi, hn::Mul(hn::PromoteTo(dd, hn::LowerHalf(dh, v)), n));
  const auto hi = hn::DemoteTo(dhi, hn::Mul(hn::PromoteTo(dd, hn::UpperHalf(dh, v)), n));
  const VI i = hn::Min(hn::Combine(di, hi, lo), vLast);
  // Bit i of the wide bits.
  const VU word = hn::BitCast(du, hn::GatherIndex(di, words, hn::ShiftRight<5>(i)));
  const VU bit = hn::And(hn::Shr(word, hn::BitCast(du, hn::And(i, hn::Set(di, 31)))), hn::Set(du, 1));
  hn::StoreU(hn::BitCast(du, i), du, index);
  hn::StoreU(hn::IfThenElse(hn::RebindMask(d, hn::Ne(bit, hn::Zero(du))), pWide, pNarrow), d, pmf);
}

void UniformIndices(const uint32_t* wideBits, uint32_t count, float pNarrow, float pWide, const float* u, int n,
                    uint32_t* index, float* pmf) {
  const DF d;
  const DI di;
  const size_t N = hn::Lanes(d);
  const VF vNarrow = hn::Set(d, pNarrow), vWide = hn::Set(d, pWide);
  const VI vLast = hn::Set(di, int32_t(count - 1));
  const int32_t* words = reinterpret_cast<const int32_t*>(wideBits);
  size_t j = 0;
  for (; j + N <= size_t(n); j += N)
    UniformVector(words, double(count), vLast, vNarrow, vWide, u + j, index + j, pmf + j);
  if (j == size_t(n)) return;
  // The last, partial vector through buffers.
  const size_t rest = size_t(n) - j;
  HWY_ALIGN float uj[16] = {}, pj[16];
  HWY_ALIGN uint32_t e[16];
  std::memcpy(uj, u + j, rest * sizeof(float));
  UniformVector(words, double(count), vLast, vNarrow, vWide, uj, e, pj);
  std::memcpy(index + j, e, rest * sizeof(uint32_t));
  std::memcpy(pmf + j, pj, rest * sizeof(float));
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(BoxesContaining);
HWY_EXPORT(DrawFromList);
HWY_EXPORT(UniformIndices);

bool uniformIndices(const uint32_t* wideBits, uint32_t count, float pNarrow, float pWide, const float* u, int n,
                    uint32_t* index, float* pmf) {
  if (scalarPinned() || count == 0 || count > (1u << 24)) return false;
  HWY_DYNAMIC_DISPATCH(UniformIndices)(wideBits, count, pNarrow, pWide, u, n, index, pmf);
  return true;
}

bool boxesContaining(const float* bounds, size_t stride, const uint32_t* ids, uint32_t n, const float* x, uint32_t* out,
                     uint32_t* count) {
  if (scalarPinned()) return false;
  HWY_DYNAMIC_DISPATCH(BoxesContaining)(bounds, stride, ids, n, x, out, count);
  return true;
}

bool drawFromList(const uint32_t* list, uint32_t count, float p, const float* u, int n, uint32_t* emitter, float* pmf) {
  if (scalarPinned() || count == 0 || count > uint32_t(INT32_MAX)) return false;
  HWY_DYNAMIC_DISPATCH(DrawFromList)(list, count, p, u, n, emitter, pmf);
  return true;
}
}  // namespace restir::simd
#endif
