// `reuse.weights=biased`: m_i = M_i / sum_j M_j (Bitterli et al. 2020, Alg. 4). The weights sum
// to one, but ignore that a neighbour's sample may be one the receiver's candidates could not
// produce, or with another density: biased (darker where neighbours differ). No target
// evaluations beyond pHat_q; biasedLanes is its form 16 pixels at a time (combineLanes).
#include "estimators/reuse_weights.h"

namespace restir {

void biasedWeights(const WeightContext& ctx, float* m) {
  for (int a = 0; a < ctx.c; ++a) m[a] = ctx.inputs[ctx.idx[a]].r->M / ctx.Msum;
}

void biasedLanes(const LaneWeightContext& ctx, float (*m)[kLanes]) {
  for (int i = 0; i < ctx.in.slots; ++i)
    for (int l = 0; l < kLanes; ++l) m[i][l] = ctx.in.slot[i].M[l] / ctx.Msum[l];
}

}  // namespace restir
