// `ris`: resampled importance sampling without reuse (Talbot et al. 2005): M candidates from
// `candidates.source` (uniform by default), target pHat = luminance (or norm, `target.channels`)
// of the unshadowed contribution, one shadow ray for the selected sample. The ReSTIR pipeline
// with reuse off.
#include "estimators/candidate_registry.h"
#include "estimators/estimators.h"

namespace restir {

std::unique_ptr<Estimator> makeRis(const RenderContext& ctx, Params& params) {
  return makeWithCandidateSource(ctx, RestirOptions::read(params, /*withReuse=*/false), params, "uniform");
}

}  // namespace restir
