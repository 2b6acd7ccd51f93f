#include "estimators/estimators.h"

#include "core/error.h"

namespace restir {

std::vector<std::string> estimatorNames() { return {"uniform", "power", "ris", "restir", "restir-bvh"}; }

std::unique_ptr<Estimator> makeEstimator(const std::string& method, const RenderContext& ctx, Params& params) {
  if (method == "uniform" || method == "power") return makeEmitterSampling(ctx, params, method);
  if (method == "ris") return makeRis(ctx, params);
  if (method == "restir") return makeRestir(ctx, params);
  if (method == "restir-bvh") return makeRestirBvh(ctx, params);
  std::string names;
  for (const auto& n : estimatorNames()) names += (names.empty() ? "" : ", ") + n;
  throw InputError("unknown method '" + method + "' (expected one of: " + names + ")");
}

}  // namespace restir
