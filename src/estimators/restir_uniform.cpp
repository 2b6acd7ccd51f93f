// `restir`: Bitterli et al. 2020 with initial candidates from `candidates.source`
// (uniform, as in the paper, or power). See restir.h for the pipeline and its keys.
#include "estimators/estimators.h"
#include "estimators/restir.h"
#include "lights/candidate_sources.h"

namespace restir {

std::unique_ptr<Estimator> makeRestir(const RenderContext& ctx, Params& params) {
  RestirOptions opt = RestirOptions::read(params, true);
  auto kind = EmitterSelector::parse(params.getString("candidates.source", "uniform", {"uniform", "power"}));
  return std::make_unique<Restir<SelectorSource>>(ctx, opt, SelectorSource(ctx.emitters, kind));
}

}  // namespace restir
