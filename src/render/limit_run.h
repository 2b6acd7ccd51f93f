// The benchmark's limit run: only the work no estimator can avoid, in a tight loop over the
// same pixels: the primary rays, the same number of shadow rays and other closest-hit rays,
// and the same number of target-function evaluations (per pixel, on fixed emitter samples),
// each in its fastest form (camera and shadow rays in Embree packets, targets in batches).
#pragma once
#include "core/counters.h"
#include "render/frame_loop.h"

namespace restir {

/// Wall time in ms of one limit frame whose work per pixel matches `perFrame` / pixels.
double limitFrameMs(const RenderContext& ctx, const Camera& camera, const WorkCounters& perFrame);

}  // namespace restir
