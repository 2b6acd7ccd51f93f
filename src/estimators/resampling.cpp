#include "estimators/resampling.h"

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

Reservoir combineReservoirs(const SurfacePoint& q, const ReuseInput* inputs, int n, const EmitterSet& set,
                            const RayTracer& tracer, const SupportTest& support, const CombineOptions& opt,
                            Sampler& rng) {
  float Msum = 0;
  for (int i = 0; i < n; ++i) {
    Msum += inputs[i].r->M;
    if (inputs[i].r->y.valid()) __builtin_prefetch(&set.emitters[inputs[i].r->y.emitter]);
  }
  StreamingReservoir s;
  for (int i = 0; i < n; ++i) {
    const Reservoir& r = *inputs[i].r;
    float u = rng.next();
    if (!r.y.valid() || r.W <= 0 || r.M <= 0) continue;
    float pHatQ = targetPdf(q, set, r.y);
    if (pHatQ <= 0) continue;
    float m;
    if (opt.weights == ReuseWeights::Biased) {
      m = r.M / Msum;
    } else if (opt.weights == ReuseWeights::Pairwise) {
      m = pairwiseWeight(i, inputs, n, r.y, set, tracer, support, opt.visibility);
    } else {
      // Generalized balance heuristic over every domain that could have produced y_i.
      float own = 0, denom = 0;
      for (int j = 0; j < n; ++j) {
        float pj = domainTarget(inputs[j], r.y, set, tracer, support, opt.visibility);
        denom += inputs[j].r->M * pj;
        if (j == i) own = inputs[j].r->M * pj;
      }
      m = denom > 0 ? own / denom : 0.0f;
    }
    s.update(r.y, m * pHatQ * r.W, pHatQ, u);
  }
  Reservoir out;
  out.y = s.y;
  out.W = s.contributionWeight();
  out.M = Msum;
  return out;
}

}  // namespace restir
