// Factory for every estimator (`--method NAME`). Each reads its own `--set` keys from params.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "core/params.h"
#include "render/frame_loop.h"

namespace restir {

/// Throws InputError for an unknown method name (listing the known ones).
std::unique_ptr<Estimator> makeEstimator(const std::string& method, const RenderContext& ctx, Params& params);
std::vector<std::string> estimatorNames();

// One file each (estimators/*.cpp).
std::unique_ptr<Estimator> makeEmitterSampling(const RenderContext& ctx, Params& params, const std::string& selection);
std::unique_ptr<Estimator> makeReference(const RenderContext& ctx, Params& params);
std::unique_ptr<Estimator> makeRis(const RenderContext& ctx, Params& params);
std::unique_ptr<Estimator> makeRestir(const RenderContext& ctx, Params& params);
std::unique_ptr<Estimator> makeRestirBvh(const RenderContext& ctx, Params& params);

}  // namespace restir
