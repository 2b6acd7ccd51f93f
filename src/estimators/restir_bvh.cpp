// `restir-bvh` (the poster): ReSTIR whose initial candidates are uniform among the emitters
// whose influence box contains the shading point, found by a point query in a BVH over the
// boxes (uniform over all emitters when none does).
// Keys: bvh.threshold (influence threshold, see candidate_sources.h), bvh.mode
// (truncated = the poster exactly, biased | defensive = mixture with uniform, unbiased),
// bvh.defensive_fraction (share of uniform candidates, 1/8 as in the authors' code),
// bvh.boxes (simple | visibility), bvh.vis_rays, bvh.clip, bvh.cache (per-thread cache of the
// boxes near the last query; the image does not depend on it); plus every `restir` key.
#include "estimators/estimators.h"
#include "estimators/restir.h"
#include "lights/candidate_sources.h"

namespace restir {

std::unique_ptr<Estimator> makeRestirBvh(const RenderContext& ctx, Params& params) {
  RestirOptions opt = RestirOptions::read(params, true);
  InfluenceOptions io;
  io.threshold = params.getFloat("bvh.threshold", io.threshold, 1e-12, 1e6);
  io.clip = params.getBool("bvh.clip", io.clip);
  io.visibility = params.getString("bvh.boxes", "simple", {"simple", "visibility"}) == "visibility";
  io.visRays = int(params.getInt("bvh.vis_rays", io.visRays, 1, 1 << 16));
  auto mode = params.getString("bvh.mode", "truncated", {"truncated", "defensive"}) == "truncated"
                  ? BvhSource::Mode::Truncated
                  : BvhSource::Mode::Defensive;
  double fraction = params.getFloat("bvh.defensive_fraction", 0.125, 0.0, 1.0);
  bool cache = params.getBool("bvh.cache", true);
  return std::make_unique<Restir<BvhSource>>(ctx, opt, BvhSource(ctx.emitters, ctx.tracer, io, mode, fraction, cache));
}

}  // namespace restir
