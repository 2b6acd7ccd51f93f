// `reuse.weights=pairwise`: pairwise MIS against the canonical input 0 (Bitterli 2022, RTXDI),
// with a_i(y) = M_i pHat_i(y) and c(y) = (M_0 / (n-1)) pHat_0(y):
//   m_i(y_i) = 1/(n-1) a_i / (a_i + c)              (i > 0)
//   m_0(y_0) = 1/(n-1) sum_{i>0} c / (a_i + c)
// They sum to one for every y and vanish outside each domain's support: unbiased, with O(n)
// target evaluations.
#include "estimators/reuse_weights.h"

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
      const float ai = ctx.inputs[i].r->M * ctx.target(i, a);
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

}  // namespace restir
