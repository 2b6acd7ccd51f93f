// Reuse in lanes (estimators/restir.h): the 16 pixels of a 4 x 4 block load their surface
// points, reproject into the previous frame, and gather their neighbours' keys and reservoirs,
// one vector lane a pixel.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/lanes_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <cstddef>

#include "estimators/resampling.h"
#include "render/gbuffer.h"
#include "simd/kernels.h"
#include "simd/ops-inl.h"
#include "simd/targets.h"

HWY_BEFORE_NAMESPACE();
namespace restir::simd::HWY_NAMESPACE {

/// similar() (restir.h) in lanes: normals n and depths `depth` of the receivers against the
/// keys' normals kn and depths kDepth.
HWY_INLINE MF SimilarLanes(const VF* n, VF depth, const VF* kn, VF kDepth, Similarity sim) {
  const DF d;
  const VF diff = hn::Abs(hn::Sub(depth, kDepth));
  return hn::And(hn::Ge(Dot3(n, kn), hn::Set(d, sim.normalCos)),
                 hn::Le(diff, hn::Mul(hn::Set(d, sim.depthRel), depth)));
}

/// Words first..first + 3 of records of `words` 32-bit words at `base`, lane l from record at[l]
/// (l < the vector's lanes): one vector per word, by quads transposed (LoadQuadsTransposed;
/// cheaper than a gather per word).
HWY_INLINE void RecordQuads(const void* base, const int32_t* at, size_t words, size_t first, VF* out) {
  const float* f = static_cast<const float*>(base);
  LoadQuadsTransposed([&](size_t l) { return f + size_t(at[l]) * words + first; }, out);
}

/// A SurfacePoint's 11 words (x, n, albedo, depth, valid), lane l from points[at[l]]: the quads
/// of words 0-3, 4-7 and 7-10.
HWY_INLINE void PointWords(const SurfacePoint* points, const int32_t* at, VF* w) {
  static_assert(sizeof(SurfacePoint) == 44 && offsetof(SurfacePoint, depth) == 36 &&
                offsetof(SurfacePoint, valid) == 40);
  VF q[4];
  RecordQuads(points, at, 11, 0, w);
  RecordQuads(points, at, 11, 4, w + 4);
  RecordQuads(points, at, 11, 7, q);
  w[8] = q[1], w[9] = q[2], w[10] = q[3];
}

void LoadReceivers(const SurfacePoint* points, const size_t* pixel, int lanes, CombineLanes& cl, float* depth,
                   uint32_t* valid) {
  const DF d;
  const DI di;
  // SurfacePoint: 11 words, `valid` the low byte of word 10.
  HWY_ALIGN int32_t at[16];
  for (int l = 0; l < 16; ++l) at[l] = int32_t(pixel[l]);
  uint32_t bits = 0;
  for (size_t l0 = 0; l0 < 16; l0 += hn::Lanes(d)) {
    VF w[11];
    PointWords(points, at + l0, w);
    for (int c = 0; c < 3; ++c) {
      hn::Store(w[c], d, cl.x[c] + l0);
      hn::Store(w[3 + c], d, cl.n[c] + l0);
      hn::Store(w[6 + c], d, cl.albedo[c] + l0);
    }
    if (depth) hn::StoreU(w[9], d, depth + l0);
    const VI validWord = hn::BitCast(di, w[10]);
    bits |= BitsOf(hn::RebindMask(d, hn::Ne(hn::And(validWord, hn::Set(di, 0xff)), hn::Zero(di)))) << l0;
  }
  *valid = bits & ((1u << lanes) - 1u);
}

/// Slot s's domain arrays, lanes l0..: the surface points points[at[l]].
HWY_INLINE void StoreDomains(const SurfacePoint* points, const int32_t* at, CombineLanes::Slot& s, size_t l0) {
  const DF d;
  VF w[11];
  PointWords(points, at, w);
  for (int c = 0; c < 3; ++c) {
    hn::Store(w[c], d, s.x[c] + l0);
    hn::Store(w[3 + c], d, s.n[c] + l0);
    hn::Store(w[6 + c], d, s.albedo[c] + l0);
  }
}

void TemporalInputs(const Reprojection& cam, Similarity sim, float cap, const NeighbourKey* prevKeys,
                    const Reservoir* prevFinal, const SurfacePoint* prevPoints, uint32_t valid, const Reservoir* r,
                    CombineLanes& cl, uint32_t* pass) {
  static_assert(sizeof(Reservoir) == 24 && offsetof(Reservoir, pHat) == 20 && sizeof(NeighbourKey) == 16);
  const DF d;
  const DI di;
  const size_t N = hn::Lanes(d);
  const VF zero = hn::Zero(d), one = hn::Set(d, 1.0f), half = hn::Set(d, 0.5f);
  const VF o[3] = {hn::Set(d, cam.origin[0]), hn::Set(d, cam.origin[1]), hn::Set(d, cam.origin[2])};
  const VF fwd[3] = {hn::Set(d, cam.forward[0]), hn::Set(d, cam.forward[1]), hn::Set(d, cam.forward[2])};
  const VF right[3] = {hn::Set(d, cam.right[0]), hn::Set(d, cam.right[1]), hn::Set(d, cam.right[2])};
  const VF up[3] = {hn::Set(d, cam.up[0]), hn::Set(d, cam.up[1]), hn::Set(d, cam.up[2])};
  HWY_ALIGN int32_t pps[16];
  uint32_t any = 0;
  // 1. The reprojection (CameraModel::projectLane) and the similarity test at the pixel pp.
  for (size_t l0 = 0; l0 < 16; l0 += N) {
    VF x[3], n[3], dv[3];
    for (int c = 0; c < 3; ++c) {
      x[c] = hn::Load(d, cl.x[c] + l0), n[c] = hn::Load(d, cl.n[c] + l0);
      dv[c] = hn::Sub(x[c], o[c]);
    }
    const VF z = Dot3(dv, fwd), zt = hn::Mul(z, hn::Set(d, cam.tanHalf));
    const MF inFront = hn::Not(hn::Le(z, zero));  // as project() tests it (NaN: in front)
    const VF sx = hn::Div(Dot3(dv, right), hn::Mul(zt, hn::Set(d, cam.aspect)));
    const VF sy = hn::Div(Dot3(dv, up), zt);
    const VF qx = hn::Mul(hn::Mul(hn::Add(sx, one), half), hn::Set(d, cam.cameraWidth));
    const VF qy = hn::Mul(hn::Mul(hn::Sub(one, sy), half), hn::Set(d, cam.cameraHeight));
    // 0 <= floor(q) < W is 0 <= q < W.
    const MF inside =
        hn::And(hn::And(hn::And(MaskOf(valid, l0), inFront), hn::And(hn::Ge(qx, zero), hn::Ge(qy, zero))),
                hn::And(hn::Lt(qx, hn::Set(d, float(cam.width))), hn::Lt(qy, hn::Set(d, float(cam.height)))));
    const hn::Mask<DI> insideI = hn::RebindMask(di, inside);
    const VI pp = hn::IfThenElseZero(
        insideI, hn::Add(hn::Mul(hn::ConvertTo(di, hn::IfThenElseZero(inside, qy)), hn::Set(di, cam.width)),
                         hn::ConvertTo(di, hn::IfThenElseZero(inside, qx))));
    hn::Store(pp, di, pps + l0);
    VF key[4];
    RecordQuads(prevKeys, pps + l0, 4, 0, key);
    const VF depth = hn::Sqrt(Dot3(dv, dv));
    const MF use = hn::And(inside, SimilarLanes(n, depth, key, key[3], sim));
    hn::Store(hn::BitCast(DU(), hn::IfThenElseZero(hn::RebindMask(di, use), hn::Set(di, 1))), DU(), pass + l0);
    any |= BitsOf(use);
  }
  if (any == 0) return;
  // 2. The inputs: r[l] (slot 0) and the history prevFinal[pp] (slot 1), its M capped
  //    (std::min(h.M, cap M): cap M where it is less).
  CombineLanes::Slot &s0 = cl.slot[0], &s1 = cl.slot[1];
  HWY_ALIGN int32_t self[16];  // r[l] for lane l
  for (int l = 0; l < 16; ++l) self[l] = l;
  for (size_t l0 = 0; l0 < 16; l0 += N) {
    // The reservoirs' words 0-3 and 2-5 (emitter, bx, by, W, M, pHat): r[l] and prevFinal[pp].
    VF r03[4], r25[4], h03[4], h25[4];
    RecordQuads(r, self + l0, 6, 0, r03);
    RecordQuads(r, self + l0, 6, 2, r25);
    RecordQuads(prevFinal, pps + l0, 6, 0, h03);
    RecordQuads(prevFinal, pps + l0, 6, 2, h25);
    hn::Store(hn::BitCast(DU(), r03[0]), DU(), s0.emitter + l0);
    hn::Store(r03[1], d, s0.bx + l0);
    hn::Store(r03[2], d, s0.by + l0);
    hn::Store(r03[3], d, s0.W + l0);
    const VF M0 = r25[2];
    hn::Store(M0, d, s0.M + l0);
    hn::Store(hn::BitCast(DU(), h03[0]), DU(), s1.emitter + l0);
    hn::Store(h03[1], d, s1.bx + l0);
    hn::Store(h03[2], d, s1.by + l0);
    hn::Store(h03[3], d, s1.W + l0);
    const VF capM = hn::Mul(hn::Set(d, cap), M0), hM = h25[2];
    hn::Store(hn::IfThenElse(hn::Lt(capM, hM), capM, hM), d, s1.M + l0);
    const VU p = hn::Load(DU(), pass + l0);
    hn::Store(p, DU(), s0.use + l0);
    hn::Store(p, DU(), s1.use + l0);
    if (prevPoints) {  // unbiased weights: the domains, and the targets there (slot 0's is pHat_q)
      StoreDomains(prevPoints, pps + l0, s1, l0);
      hn::Store(h25[3], d, s1.pHat + l0);
    }
  }
}

void NeighbourInputs(const NeighbourKey* keys, const Reservoir* current, const SurfacePoint* points, int width,
                     int height, const NeighbourLanes& nb, uint32_t receives, int k, float radius, Similarity sim,
                     CombineLanes& cl) {
  const DF d;
  const DI di;
  const size_t N = hn::Lanes(d);
  const VI vW = hn::Set(di, width), vH = hn::Set(di, height), zero = hn::Zero(di);
  const VF vRadius = hn::Set(d, radius), half = hn::Set(d, 0.5f);
  const uint32_t inUseBits = receives & ((1u << cl.lanes) - 1u);
  for (size_t l0 = 0; l0 < 16; l0 += N) {
    const VI px = hn::Load(di, nb.px + l0), py = hn::Load(di, nb.py + l0);
    const VI centre = hn::Add(hn::Mul(py, vW), px);
    const VF n[3] = {hn::Load(d, cl.n[0] + l0), hn::Load(d, cl.n[1] + l0), hn::Load(d, cl.n[2] + l0)};
    const VF depth = hn::Load(d, nb.depth + l0);
    const hn::Mask<DI> inUse = hn::RebindMask(di, MaskOf(inUseBits, l0));
    // discOffset(): int(floor(d * radius + 0.5)).
    auto offset = [&](const float* dd) {
      return hn::ConvertTo(di, hn::Floor(hn::Add(hn::Mul(hn::Load(d, dd + l0), vRadius), half)));
    };
    for (int i = 0; i < k; ++i) {
      CombineLanes::Slot& slot = cl.slot[i + 1];
      const VI nx = hn::Add(px, offset(nb.dx[i])), ny = hn::Add(py, offset(nb.dy[i]));
      const hn::Mask<DI> inImage =
          hn::And(hn::Not(hn::Or(hn::Lt(nx, zero), hn::Lt(ny, zero))), hn::And(hn::Lt(nx, vW), hn::Lt(ny, vH)));
      const hn::Mask<DI> inside = hn::And(inUse, hn::AndNot(hn::And(hn::Eq(nx, px), hn::Eq(ny, py)), inImage));
      // Lanes not in use read pixel 0 (their disc points may be stale).
      const VI q = hn::IfThenElseZero(inUse, hn::IfThenElse(inside, hn::Add(hn::Mul(ny, vW), nx), centre));
      // The neighbours' records by quads of words: the key, the reservoir's words 0-3 and 2-5.
      HWY_ALIGN int32_t at[16];
      hn::Store(q, di, at);
      VF key[4], r03[4], r25[4];
      RecordQuads(keys, at, 4, 0, key);
      RecordQuads(current, at, 6, 0, r03);
      RecordQuads(current, at, 6, 2, r25);
      const MF use = hn::And(hn::RebindMask(d, inside), SimilarLanes(n, depth, key, key[3], sim));
      hn::Store(hn::BitCast(DU(), r03[0]), DU(), slot.emitter + l0);
      hn::Store(r03[1], d, slot.bx + l0);
      hn::Store(r03[2], d, slot.by + l0);
      hn::Store(r03[3], d, slot.W + l0);
      hn::Store(r25[2], d, slot.M + l0);
      hn::Store(hn::BitCast(DU(), hn::IfThenElseZero(hn::RebindMask(di, use), hn::Set(di, 1))), DU(), slot.use + l0);
      if (points) {  // unbiased weights: the domains, and the targets there
        StoreDomains(points, at, slot, l0);
        hn::Store(r25[3], d, slot.pHat + l0);
      }
    }
  }
}

}  // namespace restir::simd::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace restir::simd {
HWY_EXPORT(LoadReceivers);
HWY_EXPORT(TemporalInputs);
HWY_EXPORT(NeighbourInputs);

bool loadReceivers(const SurfacePoint* points, size_t count, const size_t* pixel, int lanes, CombineLanes& cl,
                   float* depth, uint32_t* valid) {
  if (scalarPinned() || count * 11 > size_t(INT32_MAX)) return false;
  HWY_DYNAMIC_DISPATCH(LoadReceivers)(points, pixel, lanes, cl, depth, valid);
  return true;
}

namespace {
/// 32-bit gather indices: 6 words per reservoir of a width x height image, and 11 per surface
/// point where the domains are gathered.
bool indexable(int width, int height, bool points) {
  return uint64_t(width) * uint64_t(height) * (points ? 11 : 6) <= uint64_t(INT32_MAX);
}
}  // namespace

bool temporalInputs(const Reprojection& cam, Similarity sim, float cap, const NeighbourKey* prevKeys,
                    const Reservoir* prevFinal, const SurfacePoint* prevPoints, uint32_t valid, const Reservoir* r,
                    CombineLanes& cl, uint32_t* pass) {
  if (scalarPinned() || !indexable(cam.width, cam.height, prevPoints)) return false;
  HWY_DYNAMIC_DISPATCH(TemporalInputs)(cam, sim, cap, prevKeys, prevFinal, prevPoints, valid, r, cl, pass);
  return true;
}

bool neighbourInputs(const NeighbourKey* keys, const Reservoir* current, const SurfacePoint* points, int width,
                     int height, const NeighbourLanes& nb, uint32_t receives, int k, float radius, Similarity sim,
                     CombineLanes& cl) {
  if (scalarPinned() || !indexable(width, height, points)) return false;
  HWY_DYNAMIC_DISPATCH(NeighbourInputs)(keys, current, points, width, height, nb, receives, k, radius, sim, cl);
  return true;
}
}  // namespace restir::simd
#endif
