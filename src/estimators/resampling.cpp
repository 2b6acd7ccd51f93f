#include "estimators/resampling.h"

namespace restir {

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
