#include "estimators/resampling.h"

#include <algorithm>
#include <stdexcept>

#include "estimators/reuse_weights.h"
#include "simd/kernels.h"

namespace restir {

namespace {
/// Loads the emitter records of idx(0), ..., idx(n - 1) into structure-of-arrays columns: field f
/// of record j at soa[f * stride + j] (the record's order: p0, e1, e2, n, Le, signed area).
template <class Index>
void loadEmitterColumns(const EmitterSet& set, Index idx, int n, float* soa, int stride) {
  for (int j = 0; j < n; ++j) {
    const Emitter& e = set.emitters[idx(j)];
    const Vec3 f[5] = {e.p0, e.e1, e.e2, e.n, e.Le};
    for (int v = 0; v < 5; ++v)
      soa[3 * v * stride + j] = f[v].x, soa[(3 * v + 1) * stride + j] = f[v].y, soa[(3 * v + 2) * stride + j] = f[v].z;
    soa[15 * stride + j] = e.twoSided() ? -e.area() : e.area();
  }
}

/// pHat_x(y) of column j of loadEmitterColumns' output at barycentrics (bx, by) for a receiver at x
/// with normal nx and albedo a: unshadowedContribution and targetScore, operation for operation,
/// without branches (so that loops over the columns vectorise and equal targetPdf bit for bit).
template <TargetChannels kTarget>
[[gnu::always_inline]] inline float targetColumn(Vec3 x, Vec3 nx, Vec3 a, const float* soa, int stride, int j, float bx,
                                                 float by) {
  auto f = [&](int field) { return soa[field * stride + j]; };
  float dx = ((f(0) + f(3) * bx) + f(6) * by) - x.x;
  float dy = ((f(1) + f(4) * bx) + f(7) * by) - x.y;
  float dz = ((f(2) + f(5) * bx) + f(8) * by) - x.z;
  float dist2 = dx * dx + dy * dy + dz * dz;
  float invDist2 = 1.0f / dist2;
  float cosX = nx.x * dx + nx.y * dy + nx.z * dz;  // cosines scaled by |d|
  float cosY = -(f(9) * dx + f(10) * dy + f(11) * dz);
  cosY = f(15) < 0 ? std::fabs(cosY) : cosY;
  float s = kInvPi * cosX * cosY * invDist2 * invDist2;
  const float score = targetScore(Vec3((a.x * f(12)) * s, (a.y * f(13)) * s, (a.z * f(14)) * s), kTarget);
  bool zero = !(dist2 > 0) || cosX <= 0 || cosY <= 0;
  return zero ? 0.0f : score;
}

void targetPdfBatchImpl(const SurfacePoint& sp, const EmitterSet& set, const uint32_t* emitter, const float* bxIn,
                        const float* byIn, int n, float* pHat, float* area, float* pB = nullptr) {
  if (n <= 0) return;
  if (!sp.valid) {
    for (int j = 0; j < n; ++j) pHat[j] = 0.0f;
    if (area)
      for (int j = 0; j < n; ++j) area[j] = set.emitters[emitter[j]].area();
    if (pB) std::fill_n(pB, n, 0.0f);
    return;
  }
  localCounters().targetEvals += uint64_t(n);
  if (simd::targetPdfs(set.emitters.data(), set.size(), set.target, sp, emitter, bxIn, byIn, n, pHat, area, pB)) return;
  alignas(64) float soa[16 * kTargetBatch];
  loadEmitterColumns(
      set, [&](int j) { return emitter[j]; }, n, soa, kTargetBatch);
  const Vec3 x = sp.x, nx = sp.n, a = sp.albedo;
  withTargetChannels(set.target, [&](auto k) {
    for (int j = 0; j < n; ++j)
      pHat[j] = targetColumn<decltype(k)::value>(x, nx, a, soa, kTargetBatch, j, bxIn[j], byIn[j]);
  });
  if (area)
    for (int j = 0; j < n; ++j) area[j] = std::fabs(soa[15 * kTargetBatch + j]);
  if (pB)
    for (int j = 0; j < n; ++j) pB[j] = cosineLobeDensity(sp, set.emitters[emitter[j]], {bxIn[j], byIn[j]});
}

/// targetPdfBatchImpl on samples in an array of LightSample.
void targetPdfBatchSamples(const SurfacePoint& sp, const EmitterSet& set, const LightSample* y, int n, float* pHat,
                           float* area) {
  uint32_t e[kTargetBatch];
  float bx[kTargetBatch], by[kTargetBatch];
  for (int j = 0; j < n; ++j) e[j] = y[j].emitter, bx[j] = y[j].b.x, by[j] = y[j].b.y;
  targetPdfBatchImpl(sp, set, e, bx, by, n, pHat, area);
}
}  // namespace

void targetPdfBatch(const SurfacePoint& sp, const EmitterSet& set, const LightSample* y, int n, float* pHat,
                    float* area) {
  targetPdfBatchSamples(sp, set, y, n, pHat, area);
}

void targetPdfBatch(const SurfacePoint& sp, const EmitterSet& set, const uint32_t* emitter, const float* bx,
                    const float* by, int n, float* pHat, float* area, float* pB) {
  targetPdfBatchImpl(sp, set, emitter, bx, by, n, pHat, area, pB);
}

namespace {
/// targetPdfBatch over any n, in chunks of kTargetBatch; one by one below a few samples, where
/// the batch's set-up costs more than its lanes save (the values are the same either way).
[[gnu::always_inline]] inline void targetPdfMany(const SurfacePoint& sp, const EmitterSet& set, const LightSample* y,
                                                 int n, float* pHat) {
  if (n <= 3) {
    for (int j = 0; j < n; ++j) pHat[j] = targetPdf(sp, set, y[j]);
    return;
  }
  for (int c = 0; c < n; c += kTargetBatch) targetPdfBatch(sp, set, y + c, std::min(kTargetBatch, n - c), pHat + c);
}

}  // namespace

void WeightContext::fillSupportRow(int j, const float* q) const {
  Uninitialized<LightSample, kMaxInputs> ys;
  int at[kMaxInputs], count = 0;
  for (int a = 0; a < c; ++a)
    if (q[a] != 0.0f) ys[count] = y[a], at[count++] = a;
  bool reached[kMaxInputs];
  if (count > 0) support_.reaches(*inputs[j].sp, ys, count, reached);
  // Every answer is known now: false where the target is zero (the answer does not matter).
  rowReady_[j] = true;
  known_[j][0] = c >= 64 ? ~0ull : (1ull << c) - 1, known_[j][1] = c > 64 ? 1ull : 0ull;
  for (int a = 0; a < c; ++a) reached_[j][a] = false;
  for (int b = 0; b < count; ++b) reached_[j][at[b]] = reached[b];
}

void WeightContext::targets(int j, float* p) const {
  for (int a = 0; a < c; ++a) p[a] = 0.0f;
  const ReuseInput& in = inputs[j];
  if (!in.sp->valid || in.r->M <= 0) return;
  // 1. The targets of every candidate, in batches.
  float q[kMaxInputs];
  if (in.set)
    for (int a = 0; a < c; ++a) q[a] = shiftedTarget(*in.sp, *in.set, set_, y[a]);
  else
    targetPdfMany(*in.sp, set_, y, c, q);
  // 2. The support where the target is not zero, the whole row at once (one preparation of
  //    the domain), then the visibility.
  if (!full_) fillSupportRow(j, q);
  for (int a = 0; a < c; ++a) {
    if (q[a] == 0.0f || !inSupport(j, a)) continue;
    if (q[a] > 0 && visibility_ && !sampleVisible(tracer_, *in.sp, set_, y[a])) continue;
    p[a] = q[a];
  }
}

const ReuseWeight* defaultReuseWeight() { return &reuseWeights().front(); }

Reservoir combineReservoirs(const SurfacePoint& q, const ReuseInput* inputs, int n, const EmitterSet& set,
                            const RayTracer& tracer, const SupportTest& support, const CombineOptions& opt,
                            Sampler& rng) {
  constexpr int kMax = WeightContext::kMaxInputs;
  if (n > kMax) throw std::logic_error("combineReservoirs: more than 65 inputs");
  // 1. M = sum M_i, one uniform number per input, and the samples y_i that count, with their
  //    inputs' M_i and W_i.
  float Msum = 0, u[kMax], Mi[kMax], Wi[kMax];
  Uninitialized<LightSample, kMax> y;
  int idx[kMax], c = 0;
  for (int i = 0; i < n; ++i) {
    const Reservoir& r = *inputs[i].r;
    Msum += r.M;
    u[i] = rng.next();
    if (!r.y.valid() || r.W <= 0 || r.M <= 0) continue;
    __builtin_prefetch(&set.emitters[r.y.emitter]);
    y[c] = r.y, idx[c] = i, Mi[c] = r.M, Wi[c++] = r.W;
  }
  // 2. pHat_q(y_i), evaluated at q; the samples with pHat_q > 0 are the candidates.
  float pHatQ[kMax];
  targetPdfMany(q, set, y, c, pHatQ);
  int kept = 0;
  for (int a = 0; a < c; ++a)
    if (pHatQ[a] > 0) y[kept] = y[a], idx[kept] = idx[a], Mi[kept] = Mi[a], Wi[kept] = Wi[a], pHatQ[kept++] = pHatQ[a];
  c = kept;
  // 3. MIS weights m_i(y_i) (reuse_*.cpp).
  float m[kMax];
  opt.weights->weights(WeightContext(inputs, n, y, idx, c, Msum, set, tracer, support, opt.visibility), m);
  // 4. Resample: w_i = m_i pHat_q(y_i) W_i.
  float w[kMax], us[kMax];
  for (int a = 0; a < c; ++a) w[a] = m[a] * pHatQ[a] * Wi[a];
  for (int a = 0; a < c; ++a) us[a] = u[idx[a]];
  StreamingReservoir s;
  for (int a = 0; a < c; a += kTargetBatch)
    s.updateBlock(y + a, w + a, pHatQ + a, us + a, std::min(kTargetBatch, c - a));
  Reservoir out;
  out.y = s.y;
  out.W = s.contributionWeight();
  out.M = Msum;
  out.pHat = s.pHatY;  // 0 when nothing was kept
  return out;
}

namespace {
/// pHat at per-lane receivers (x, n, albedo) of the lanes' samples (e[l], (bx[l], by[l])).
void targetLanes(const EmitterSet& set, const uint32_t* e, const float* bx, const float* by, const float (*x)[kLanes],
                 const float (*n)[kLanes], const float (*albedo)[kLanes], float* pHat) {
  if (simd::targetPdfLanes(set.emitters.data(), set.size(), set.target, e, bx, by, x, n, albedo, pHat)) return;
  alignas(64) float soa[16 * kLanes];
  loadEmitterColumns(
      set, [&](int l) { return e[l]; }, kLanes, soa, kLanes);
  withTargetChannels(set.target, [&](auto k) {
    for (int l = 0; l < kLanes; ++l)
      pHat[l] = targetColumn<decltype(k)::value>(Vec3(x[0][l], x[1][l], x[2][l]), Vec3(n[0][l], n[1][l], n[2][l]),
                                                 Vec3(albedo[0][l], albedo[1][l], albedo[2][l]), soa, kLanes, l, bx[l],
                                                 by[l]);
  });
}

/// The lanes where slot j's domain takes slot i's sample (slot j in use with M_j > 0, slot i
/// with a sample) into on[l], with the sample's emitter in e[l] (0 elsewhere); returns their
/// count.
uint32_t targetLanesOn(const LaneWeightContext& ctx, int j, int i, uint32_t* on, uint32_t* e) {
  const CombineLanes::Slot &dj = ctx.in.slot[j], &si = ctx.in.slot[i];
  uint32_t evals = 0;
  if (simd::targetLanesOn(dj.use, ctx.sample[i], dj.M, si.emitter, on, e, &evals)) return evals;
  for (int l = 0; l < kLanes; ++l) {
    on[l] = dj.use[l] & ctx.sample[i][l] & uint32_t(dj.M[l] > 0);
    e[l] = on[l] ? si.emitter[l] : 0u;
    evals += on[l];
  }
  return evals;
}

/// out[l] = value[l] in the lanes `on`, 0 in the others.
void onLanes(const uint32_t* on, const float* value, float* out) {
  if (!simd::onLanes(on, value, out))
    for (int l = 0; l < kLanes; ++l) out[l] = on[l] ? value[l] : 0.0f;
}
}  // namespace

void LaneWeightContext::ownTarget(int i, float* out) const {
  alignas(64) uint32_t e[kLanes], on[kLanes];
  targetLanesOn(*this, i, i, on, e);
  onLanes(on, i == 0 ? pHatQ[0] : in.slot[i].pHat, out);  // slot 0's domain is the receiver
}

void LaneWeightContext::target(int j, int i, float* out) const {
  const CombineLanes::Slot &dj = in.slot[j], &si = in.slot[i];
  alignas(64) uint32_t e[kLanes], on[kLanes];
  // 1. The lanes that evaluate.
  const uint32_t evals = targetLanesOn(*this, j, i, on, e);
  // 2. Their targets (slot 0's domain is the receiver: pHat_0 = pHat_q, already evaluated), 0
  //    in the others.
  const float* value = pHatQ[i];
  if (j > 0) {
    if (evals > 0) {
      targetLanes(set, e, si.bx, si.by, dj.x, dj.n, dj.albedo, out);
      localCounters().targetEvals += evals;
    }
    value = out;
  }
  onLanes(on, value, out);
}

void combineLanes(const CombineLanes& in, const EmitterSet& set, const ReuseWeight& weight, Reservoir* out) {
  constexpr int L = kLanes;
  const int lanes = in.lanes;
  if (lanes <= 0) return;
  if (!weight.lanes) throw std::logic_error("combineLanes: weight '" + weight.name + "' has no lanes form");
  // 1. M = sum M_i and n over each lane's inputs, in slot order (+ 0 for a slot not taken leaves
  //    the sum as a skipped input does).
  // 2. Slot by slot across the lanes: the samples that count (combineReservoirs' test, NaN
  //    included: an input counts unless y is invalid or W, M <= 0) and pHat_q of each.
  //    Both steps in one SIMD pass (simd::combineInputs), or in the scalar form below.
  alignas(64) float Msum[L] = {}, count[L] = {};
  alignas(64) float pHatQ[CombineLanes::kSlots][L];
  alignas(64) uint32_t sample[CombineLanes::kSlots][L];
  uint64_t evals = 0;
  if (!simd::combineInputs(set.emitters.data(), set.target, in, Msum, count, pHatQ, sample, &evals)) {
    for (int i = 0; i < in.slots; ++i) {
      const CombineLanes::Slot& s = in.slot[i];
      for (int l = 0; l < L; ++l) {
        const uint32_t use = uint32_t(l < lanes) & s.use[l];
        Msum[l] += use ? s.M[l] : 0.0f;
        count[l] += use ? 1.0f : 0.0f;
      }
    }
    alignas(64) uint32_t e[L];
    for (int i = 0; i < in.slots; ++i) {
      const CombineLanes::Slot& s = in.slot[i];
      uint32_t anyValid = 0;
      for (int l = 0; l < L; ++l) {
        const uint32_t use = uint32_t(l < lanes) & s.use[l];
        sample[i][l] = use & uint32_t(s.emitter[l] != UINT32_MAX) & uint32_t(!(s.W[l] <= 0)) & uint32_t(!(s.M[l] <= 0));
        e[l] = sample[i][l] ? s.emitter[l] : 0u;
        anyValid += sample[i][l];
      }
      evals += anyValid;
      if (anyValid > 0) targetLanes(set, e, s.bx, s.by, in.x, in.n, in.albedo, pHatQ[i]);
      for (int l = 0; l < L; ++l) pHatQ[i][l] = sample[i][l] ? pHatQ[i][l] : 0.0f;
    }
  }
  localCounters().targetEvals += evals;
  // 3. The weights m_i (reuse_*.cpp).
  alignas(64) float m[CombineLanes::kSlots][L];
  weight.lanes(LaneWeightContext{in, set, Msum, count, pHatQ, sample}, m);
  // 4. Resample: w_i = m_i pHat_q(y_i) W_i, the weighted reservoir's running sum and keep test
  //    (in one SIMD pass, simd::resampleSlots, or in the scalar form below), the keep numbers
  //    from each lane's stream, one dimension per input in use. Every lane computes every value;
  //    a slot not taken, or a sample without weight, contributes w = 0 and is never kept.
  alignas(64) float wSum[L] = {}, pHatY[L] = {};
  alignas(64) int32_t kept[L];
  if (!simd::resampleSlots(in, m, pHatQ, sample, wSum, kept, pHatY)) {
    alignas(64) uint32_t taken[L] = {};
    for (int l = 0; l < L; ++l) kept[l] = -1;
    for (int i = 0; i < in.slots; ++i) {
      const CombineLanes::Slot& s = in.slot[i];
      for (int l = 0; l < L; ++l) {
        const float u = Sampler::first(Sampler::hash(in.key[l], in.dim[l] + taken[l]));
        taken[l] += uint32_t(l < lanes) & s.use[l];
        const float p = pHatQ[i][l];
        const float w = (sample[i][l] & uint32_t(p > 0)) ? m[i][l] * p * s.W[l] : 0.0f;
        const float sum = wSum[l] + (w > 0 ? w : 0.0f);
        wSum[l] = sum;
        const bool keep = (w > 0) & (u * sum < w);
        kept[l] = keep ? i : kept[l];
        pHatY[l] = keep ? p : pHatY[l];
      }
    }
  }
  // 5. W = wSum / pHat_q(y), M = sum M_i.
  for (int l = 0; l < lanes; ++l) {
    Reservoir r;
    if (kept[l] >= 0) {
      const CombineLanes::Slot& s = in.slot[kept[l]];
      r.y = {s.emitter[l], {s.bx[l], s.by[l]}};
      r.W = pHatY[l] > 0 ? wSum[l] / pHatY[l] : 0.0f;
      r.pHat = pHatY[l];
    }
    r.M = Msum[l];
    out[l] = r;
  }
}

}  // namespace restir
