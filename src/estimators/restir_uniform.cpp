// `restir`: Bitterli et al. 2020 with initial candidates from `candidates.source`
// (uniform, as in the paper, or power). See restir.h for the pipeline and its keys.
#include "estimators/estimators.h"
#include "estimators/restir.h"
#include "lights/candidate_sources.h"

namespace restir {

std::unique_ptr<Estimator> makeRestir(const RenderContext& ctx, Params& params) {
  RestirOptions opt = RestirOptions::read(params, /*withReuse=*/true);
  return std::make_unique<Restir<SelectorSource>>(ctx, opt, SelectorSource::fromParams(ctx.emitters, params));
}

}  // namespace restir
