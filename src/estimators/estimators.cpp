#include "estimators/estimators.h"

#include "core/error.h"

namespace restir {

std::vector<std::string> estimatorNames() { return {"uniform", "power"}; }

std::unique_ptr<Estimator> makeEstimator(const std::string& method, const RenderContext& ctx, Params& params) {
  if (method == "uniform" || method == "power") return makeEmitterSampling(ctx, params, method);
  std::string names;
  for (const auto& n : estimatorNames()) names += (names.empty() ? "" : ", ") + n;
  throw InputError("unknown method '" + method + "' (expected one of: " + names + ")");
}

}  // namespace restir
