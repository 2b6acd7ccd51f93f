#include "estimators/reuse_weights.h"

#include "core/error.h"

namespace restir {

// One file each.
void biasedWeights(const WeightContext& ctx, float* m);  // reuse_biased.cpp
void biasedLanes(const LaneWeightContext& ctx, float (*m)[kLanes]);
void balanceWeights(const WeightContext& ctx, float* m);  // reuse_balance.cpp
void balanceLanes(const LaneWeightContext& ctx, float (*m)[kLanes]);
void pairwiseWeights(const WeightContext& ctx, float* m);  // reuse_pairwise.cpp
void pairwiseLanes(const LaneWeightContext& ctx, float (*m)[kLanes]);
void supportWeights(const WeightContext& ctx, float* m);  // reuse_support.cpp

const std::vector<ReuseWeight>& reuseWeights() {
  static const std::vector<ReuseWeight> all = {
      {"biased", "m_i = M_i / sum_j M_j (Bitterli et al. 2020, Alg. 4): fast, biased", biasedWeights, biasedLanes},
      {"unbiased", "generalized balance heuristic over the domains' targets (Lin et al. 2022): O(n^2)", balanceWeights,
       balanceLanes, true},
      {"pairwise", "pairwise MIS against the canonical reservoir (Bitterli 2022): O(n), unbiased", pairwiseWeights,
       pairwiseLanes, true},
      {"support", "m_i = M_i / sum of M_j over the domains that can produce y_i (Bitterli et al. 2020, Alg. 6)",
       supportWeights},
  };
  return all;
}

const ReuseWeight& reuseWeight(const std::string& name) {
  std::string list;
  for (const ReuseWeight& w : reuseWeights()) {
    if (w.name == name) return w;
    list += (list.empty() ? "" : "|") + w.name;
  }
  throw InputError("--set reuse.weights=" + name + ": expected one of " + list);
}

}  // namespace restir
