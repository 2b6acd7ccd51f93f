// `reuse.weights=unbiased`: the generalized balance heuristic (Lin et al. 2022, eq. 36):
//   m_i(y_i) = M_i pHat_i(y_i) / sum_j M_j pHat_j(y_i),
// pHat_j zero outside domain j's support. Sums to one over the domains that can produce y:
// unbiased. Every candidate is evaluated at every other domain: O(n^2) target evaluations
// (in lanes, pHat_i(y_i) is the value input i's reservoir stores).
#include "estimators/reuse_weights.h"

namespace restir {

void balanceWeights(const WeightContext& ctx, float* m) {
  constexpr int kMax = WeightContext::kMaxInputs;
  // 1. P[j][a] = pHat_j(y_a), one domain at a time, in batches over the candidates.
  float P[kMax][kMax];
  for (int j = 0; j < ctx.n; ++j) ctx.targets(j, P[j]);
  // 2. m_a = M_i P[i][a] / sum_j M_j P[j][a], i the input candidate a came from.
  for (int a = 0; a < ctx.c; ++a) {
    float own = 0, denom = 0;
    for (int j = 0; j < ctx.n; ++j) {
      denom += ctx.inputs[j].r->M * P[j][a];
      if (j == ctx.idx[a]) own = ctx.inputs[j].r->M * P[j][a];
    }
    m[a] = denom > 0 ? own / denom : 0.0f;
  }
}

void balanceLanes(const LaneWeightContext& ctx, float (*m)[kLanes]) {
  const CombineLanes& in = ctx.in;
  alignas(64) float t[kLanes], own[kLanes], denom[kLanes];
  for (int i = 0; i < in.slots; ++i) {
    // m_i = M_i pHat_i(y_i) / sum_j M_j pHat_j(y_i), the sum over the lane's inputs in order.
    for (int l = 0; l < kLanes; ++l) own[l] = denom[l] = 0.0f;
    for (int j = 0; j < in.slots; ++j) {
      const CombineLanes::Slot& sj = in.slot[j];
      if (j == i)
        ctx.ownTarget(i, t);  // pHat_i(y_i): the reservoir's own
      else
        ctx.target(j, i, t);
      for (int l = 0; l < kLanes; ++l) {
        const float a = sj.M[l] * t[l];
        denom[l] += sj.use[l] ? a : 0.0f;
        own[l] = j == i ? a : own[l];
      }
    }
    for (int l = 0; l < kLanes; ++l) m[i][l] = denom[l] > 0 ? own[l] / denom[l] : 0.0f;
  }
}

}  // namespace restir
