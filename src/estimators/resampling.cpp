#include "estimators/resampling.h"

#include <algorithm>
#include <stdexcept>

namespace restir {

void targetPdfBatch(const SurfacePoint& sp, const EmitterSet& set, const LightSample* y, int n, float* pHat,
                    float* area) {
  if (n <= 0) return;
  if (!sp.valid) {
    for (int j = 0; j < n; ++j) pHat[j] = 0.0f;
    if (area)
      for (int j = 0; j < n; ++j) area[j] = set.emitters[y[j].emitter].area();
    return;
  }
  localCounters().targetEvals += uint64_t(n);
  // Transpose: one emitter record (one cache line) per sample into structure-of-arrays lanes.
  alignas(64) float p0[3][kTargetBatch], e1[3][kTargetBatch], e2[3][kTargetBatch], en[3][kTargetBatch],
      Le[3][kTargetBatch], bx[kTargetBatch], by[kTargetBatch], signedArea[kTargetBatch];
  for (int j = 0; j < n; ++j) {
    const Emitter& e = set.emitters[y[j].emitter];
    p0[0][j] = e.p0.x, p0[1][j] = e.p0.y, p0[2][j] = e.p0.z;
    e1[0][j] = e.e1.x, e1[1][j] = e.e1.y, e1[2][j] = e.e1.z;
    e2[0][j] = e.e2.x, e2[1][j] = e.e2.y, e2[2][j] = e.e2.z;
    en[0][j] = e.n.x, en[1][j] = e.n.y, en[2][j] = e.n.z;
    Le[0][j] = e.Le.x, Le[1][j] = e.Le.y, Le[2][j] = e.Le.z;
    bx[j] = y[j].b.x, by[j] = y[j].b.y;
    signedArea[j] = e.twoSided() ? -e.area() : e.area();
  }
  // unshadowedContribution and luminance, operation for operation, without branches.
  const Vec3 x = sp.x, nx = sp.n, a = sp.albedo;
#pragma GCC ivdep
  for (int j = 0; j < n; ++j) {
    float dx = ((p0[0][j] + e1[0][j] * bx[j]) + e2[0][j] * by[j]) - x.x;
    float dy = ((p0[1][j] + e1[1][j] * bx[j]) + e2[1][j] * by[j]) - x.y;
    float dz = ((p0[2][j] + e1[2][j] * bx[j]) + e2[2][j] * by[j]) - x.z;
    float dist2 = dx * dx + dy * dy + dz * dz;
    float invDist = 1.0f / std::sqrt(dist2);
    float wx = dx * invDist, wy = dy * invDist, wz = dz * invDist;
    float cosX = nx.x * wx + nx.y * wy + nx.z * wz;
    float cosY = -(en[0][j] * wx + en[1][j] * wy + en[2][j] * wz);
    cosY = signedArea[j] < 0 ? std::fabs(cosY) : cosY;
    float s = kInvPi * cosX * cosY / dist2;
    float lum = 0.2126f * ((a.x * Le[0][j]) * s) + 0.7152f * ((a.y * Le[1][j]) * s) + 0.0722f * ((a.z * Le[2][j]) * s);
    bool zero = !(dist2 > 0) || cosX <= 0 || cosY <= 0;
    pHat[j] = zero ? 0.0f : lum;
  }
  if (area)
    for (int j = 0; j < n; ++j) area[j] = std::fabs(signedArea[j]);
}

namespace {
/// pHat_j(y) as the MIS weights see it: zero outside the domain's support, times visibility
/// when requested.
float domainTarget(const ReuseInput& in, const LightSample& y, const EmitterSet& set, const RayTracer& tracer,
                   const SupportTest& support, bool visibility) {
  if (!in.sp->valid || in.r->M <= 0) return 0.0f;
  if (!support(in.sp->x, in.relevantCount, y.emitter)) return 0.0f;
  float p = targetPdf(*in.sp, set, y);
  if (p > 0 && visibility && !sampleVisible(tracer, *in.sp, set, y)) return 0.0f;
  return p;
}
}  // namespace

namespace {
/// Pairwise MIS weights for n - 1 non-canonical inputs against the canonical inputs[0], with
/// a_i(y) = M_i pHat_i(y) and c(y) = (M_0 / (n-1)) pHat_0(y):
///   m_i(y_i) = 1/(n-1) a_i / (a_i + c)                     (i > 0)
///   m_0(y_0) = 1/(n-1) sum_{i>0} c / (a_i + c)
/// They sum to one for every y and vanish outside each domain's support: unbiased.
float pairwiseWeight(int i, const ReuseInput* inputs, int n, const LightSample& y, const EmitterSet& set,
                     const RayTracer& tracer, const SupportTest& support, bool visibility) {
  if (n == 1) return 1.0f;
  const float k = float(n - 1);
  const float c = inputs[0].r->M / k * domainTarget(inputs[0], y, set, tracer, support, visibility);
  if (i > 0) {
    float a = inputs[i].r->M * domainTarget(inputs[i], y, set, tracer, support, visibility);
    return a + c > 0 ? a / (a + c) / k : 0.0f;
  }
  float m = 0;
  for (int j = 1; j < n; ++j) {
    float a = inputs[j].r->M * domainTarget(inputs[j], y, set, tracer, support, visibility);
    m += a + c > 0 ? c / (a + c) : 0.0f;
  }
  return m / k;
}
}  // namespace

namespace {
/// A stack array of light samples left uninitialised (every element is written before use).
template <int N>
struct SampleArray {
  union {
    LightSample v[N];
  };
  SampleArray() {}
  LightSample& operator[](int i) { return v[i]; }
  operator LightSample*() { return v; }
};

/// targetPdfBatch over any n, in chunks of kTargetBatch; one by one below a few samples, where
/// the transpose costs more than the lanes save (the values are the same either way).
void targetPdfMany(const SurfacePoint& sp, const EmitterSet& set, const LightSample* y, int n, float* pHat) {
  if (n <= 3) {
    for (int j = 0; j < n; ++j) pHat[j] = targetPdf(sp, set, y[j]);
    return;
  }
  for (int c = 0; c < n; c += kTargetBatch) targetPdfBatch(sp, set, y + c, std::min(kTargetBatch, n - c), pHat + c);
}

/// Generalized balance heuristic weights m_i(y_i) = M_i pHat_i(y_i) / sum_j M_j pHat_j(y_i) for
/// the candidates cand[0..c) (input indices idx[]), with pHat_j the domain targets: the matrix
/// P[j][a] = pHat_j(y_a) is filled one domain at a time, in SIMD lanes over the candidates
/// inside the domain's support.
[[gnu::noinline]] void balanceWeights(const ReuseInput* inputs, int n, const LightSample* cand, const int* idx, int c,
                    const EmitterSet& set, const RayTracer& tracer, const SupportTest& support, bool visibility,
                    float* m) {
  constexpr int kMax = 65;  // reuse.k <= 64, plus the canonical input
  float P[kMax][kMax];
  SampleArray<kMax> ys;
  int at[kMax];
  float p[kMax];
  for (int j = 0; j < n; ++j) {
    for (int a = 0; a < c; ++a) P[j][a] = 0.0f;
    const ReuseInput& in = inputs[j];
    if (!in.sp->valid || in.r->M <= 0) continue;
    int cnt = 0;
    for (int a = 0; a < c; ++a)
      if (support(in.sp->x, in.relevantCount, cand[a].emitter)) ys[cnt] = cand[a], at[cnt++] = a;
    targetPdfMany(*in.sp, set, ys, cnt, p);
    for (int b = 0; b < cnt; ++b) {
      if (p[b] > 0 && visibility && !sampleVisible(tracer, *in.sp, set, ys[b])) p[b] = 0.0f;
      P[j][at[b]] = p[b];
    }
  }
  for (int a = 0; a < c; ++a) {
    float own = 0, denom = 0;
    for (int j = 0; j < n; ++j) {
      denom += inputs[j].r->M * P[j][a];
      if (j == idx[a]) own = inputs[j].r->M * P[j][a];
    }
    m[a] = denom > 0 ? own / denom : 0.0f;
  }
}
}  // namespace

Reservoir combineReservoirs(const SurfacePoint& q, const ReuseInput* inputs, int n, const EmitterSet& set,
                            const RayTracer& tracer, const SupportTest& support, const CombineOptions& opt,
                            Sampler& rng) {
  constexpr int kMax = 65;
  if (n > kMax) throw std::logic_error("combineReservoirs: more than 65 inputs");
  // 1. M = sum M_i, one uniform number per input, and the inputs' samples y_i that count.
  float Msum = 0, u[kMax];
  SampleArray<kMax> y;
  int idx[kMax], c = 0;
  for (int i = 0; i < n; ++i) {
    const Reservoir& r = *inputs[i].r;
    Msum += r.M;
    u[i] = rng.next();
    if (!r.y.valid() || r.W <= 0 || r.M <= 0) continue;
    __builtin_prefetch(&set.emitters[r.y.emitter]);
    y[c] = r.y, idx[c++] = i;
  }
  // 2. pHat_q(y_i), evaluated at q; the samples with pHat_q > 0 are the candidates.
  float pHatQ[kMax];
  targetPdfMany(q, set, y, c, pHatQ);
  int kept = 0;
  for (int a = 0; a < c; ++a)
    if (pHatQ[a] > 0) y[kept] = y[a], idx[kept] = idx[a], pHatQ[kept++] = pHatQ[a];
  c = kept;
  // 3. MIS weights m_i(y_i).
  float m[kMax];
  if (opt.weights == ReuseWeights::Biased) {
    for (int a = 0; a < c; ++a) m[a] = inputs[idx[a]].r->M / Msum;
  } else if (opt.weights == ReuseWeights::Pairwise) {
    for (int a = 0; a < c; ++a) m[a] = pairwiseWeight(idx[a], inputs, n, y[a], set, tracer, support, opt.visibility);
  } else {
    balanceWeights(inputs, n, y, idx, c, set, tracer, support, opt.visibility, m);
  }
  // 4. Resample: w_i = m_i pHat_q(y_i) W_i.
  float w[kMax], us[kMax];
  for (int a = 0; a < c; ++a) {
    w[a] = m[a] * pHatQ[a] * inputs[idx[a]].r->W;
    us[a] = u[idx[a]];
  }
  StreamingReservoir s;
  for (int a = 0; a < c; a += kTargetBatch) s.updateBlock(y + a, w + a, pHatQ + a, us + a, std::min(kTargetBatch, c - a));
  Reservoir out;
  out.y = s.y;
  out.W = s.contributionWeight();
  out.M = Msum;
  return out;
}

}  // namespace restir
