// `reuse.weights=support`: m_i = M_i / sum_{j : pHat_j(y_i) > 0} M_j (Bitterli et al. 2020,
// Alg. 6, the 1/Z weights): each sample's weight shared among the domains that can produce it,
// by their confidence only. Unbiased; one target evaluation per (domain, candidate).
#include "estimators/reuse_weights.h"

namespace restir {

void supportWeights(const WeightContext& ctx, float* m) {
  for (int a = 0; a < ctx.c; ++a) {
    float denom = 0;
    for (int j = 0; j < ctx.n; ++j) denom += ctx.target(j, a) > 0 ? ctx.inputs[j].r->M : 0.0f;
    const float own = ctx.target(ctx.idx[a], a) > 0 ? ctx.inputs[ctx.idx[a]].r->M : 0.0f;
    m[a] = denom > 0 ? own / denom : 0.0f;
  }
}

}  // namespace restir
