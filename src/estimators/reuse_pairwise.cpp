// `reuse.weights=pairwise`: pairwise MIS against the canonical input 0 (Bitterli 2022, RTXDI),
// with a_i(y) = M_i pHat_i(y) and c(y) = (M_0 / (n-1)) pHat_0(y):
//   m_i(y_i) = 1/(n-1) a_i / (a_i + c)              (i > 0)
//   m_0(y_0) = 1/(n-1) sum_{i>0} c / (a_i + c)
// They sum to one for every y and vanish outside each domain's support: unbiased, with O(n)
// target evaluations (pHat_i(y_i), the target of input i's sample at its own domain, is the
// value its reservoir stores).
#include "core/counters.h"
#include "estimators/reuse_weights.h"
#include "simd/kernels.h"

namespace restir {

void pairwiseWeights(const WeightContext& ctx, float* m) {
  const int n = ctx.n;
  for (int a = 0; a < ctx.c; ++a) {
    const int i = ctx.idx[a];
    if (n == 1) {
      m[a] = 1.0f;
      continue;
    }
    const float k = float(n - 1);
    const float c = ctx.inputs[0].r->M / k * ctx.target(0, a);
    if (i > 0) {
      const float ai = ctx.inputs[i].r->M * ctx.ownTarget(i, a);
      m[a] = ai + c > 0 ? ai / (ai + c) / k : 0.0f;
      continue;
    }
    float sum = 0;
    for (int j = 1; j < n; ++j) {
      const float aj = ctx.inputs[j].r->M * ctx.target(j, a);
      sum += aj + c > 0 ? c / (aj + c) : 0.0f;
    }
    m[a] = sum / k;
  }
}

void pairwiseLanes(const LaneWeightContext& ctx, float (*m)[kLanes]) {
  uint64_t evals = 0;
  if (simd::pairwiseLanes(ctx.set.emitters.data(), ctx.set.target, ctx.in, ctx.count, ctx.pHatQ, ctx.sample, m,
                          &evals)) {
    localCounters().targetEvals += evals;
    return;
  }
  const CombineLanes& in = ctx.in;
  const CombineLanes::Slot& s0 = in.slot[0];
  alignas(64) float k[kLanes], c[kLanes], t[kLanes], sum[kLanes];
  for (int l = 0; l < kLanes; ++l) k[l] = ctx.count[l] - 1.0f;
  for (int i = 0; i < in.slots; ++i) {
    // c = M_0 / k pHat_0(y_i).
    ctx.target(0, i, t);
    for (int l = 0; l < kLanes; ++l) c[l] = s0.M[l] / k[l] * t[l];
    if (i > 0) {
      ctx.ownTarget(i, t);
      for (int l = 0; l < kLanes; ++l) {
        const float ai = in.slot[i].M[l] * t[l];
        m[i][l] = ctx.count[l] == 1.0f ? 1.0f : (ai + c[l] > 0 ? ai / (ai + c[l]) / k[l] : 0.0f);
      }
      continue;
    }
    // The canonical sample against every other input, in input order.
    for (int l = 0; l < kLanes; ++l) sum[l] = 0.0f;
    for (int j = 1; j < in.slots; ++j) {
      ctx.target(j, 0, t);
      const CombineLanes::Slot& sj = in.slot[j];
      for (int l = 0; l < kLanes; ++l) {
        const float aj = sj.M[l] * t[l];
        sum[l] += (sj.use[l] & uint32_t(aj + c[l] > 0)) ? c[l] / (aj + c[l]) : 0.0f;
      }
    }
    for (int l = 0; l < kLanes; ++l) m[0][l] = ctx.count[l] == 1.0f ? 1.0f : sum[l] / k[l];
  }
}

}  // namespace restir
