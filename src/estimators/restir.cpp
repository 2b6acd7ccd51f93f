// `restir`: Bitterli et al. 2020 with initial candidates from `candidates.source` (uniform, as
// in the paper, by default); `restir-bvh`: the same with the poster's source (`bvh`) by default.
// See restir.h for the pipeline and its keys, candidate_registry.cpp for the sources.
#include "estimators/candidate_registry.h"
#include "estimators/estimators.h"

namespace restir {

std::unique_ptr<Estimator> makeRestir(const RenderContext& ctx, Params& params) {
  return makeWithCandidateSource(ctx, RestirOptions::read(params, /*withReuse=*/true), params, "uniform");
}

std::unique_ptr<Estimator> makeRestirBvh(const RenderContext& ctx, Params& params) {
  return makeWithCandidateSource(ctx, RestirOptions::read(params, /*withReuse=*/true), params, "bvh");
}

}  // namespace restir
