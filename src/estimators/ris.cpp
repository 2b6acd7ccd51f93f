// `ris`: resampled importance sampling without reuse (Talbot et al. 2005): M candidates from
// `candidates.source` (uniform | power), target pHat = luminance of the unshadowed
// contribution, one shadow ray for the selected sample. The ReSTIR pipeline with reuse off.
#include "estimators/estimators.h"
#include "estimators/restir.h"
#include "lights/candidate_sources.h"

namespace restir {

std::unique_ptr<Estimator> makeRis(const RenderContext& ctx, Params& params) {
  RestirOptions opt = RestirOptions::read(params, /*withReuse=*/false);
  return std::make_unique<Restir<SelectorSource>>(ctx, opt, SelectorSource::fromParams(ctx.emitters, params));
}

}  // namespace restir
