// `reuse.weights=biased`: m_i = M_i / sum_j M_j (Bitterli et al. 2020, Alg. 4). The weights sum
// to one, but ignore that a neighbour's sample may be one the receiver's candidates could not
// produce, or with another density: biased (darker where neighbours differ). No target
// evaluations beyond pHat_q; combineBiasedLanes is its form 16 pixels at a time.
#include "estimators/reuse_weights.h"

namespace restir {

void biasedWeights(const WeightContext& ctx, float* m) {
  for (int a = 0; a < ctx.c; ++a) m[a] = ctx.inputs[ctx.idx[a]].r->M / ctx.Msum;
}

}  // namespace restir
