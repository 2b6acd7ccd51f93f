#include "estimators/candidate_registry.h"

#include <stdexcept>

#include "core/error.h"
#include "lights/bvh_source.h"
#include "lights/grid_source.h"
#include "lights/selector_source.h"
#include "lights/tile_source.h"
#include "lights/tree_source.h"

namespace restir {

namespace {
SelectorSource uniformSource(const EmitterSet& set, const RayTracer&, Params&) {
  return {set, EmitterSelector::Kind::Uniform};
}
SelectorSource powerSource(const EmitterSet& set, const RayTracer&, Params&) {
  return {set, EmitterSelector::Kind::Power};
}

std::vector<CandidateSourceEntry>& entries() {
  static std::vector<CandidateSourceEntry> all = {
      {"uniform", "every emitter 1/N (Bitterli et al. 2020)", restirWith<uniformSource>},
      {"power", "emitters in proportion to their power (alias table)", restirWith<powerSource>},
      {"bvh", "the poster: uniform among the emitters whose influence box holds x (bvh.* keys)",
       restirWith<makeBvhSource>},
      {"tree", "a light BVH with importance sampling (Conty Estevez and Kulla 2018; tree.cut): unbiased",
       restirWith<makeTreeSource>},
      {"grid", "a world-space grid of light-tree cuts, one per cell and normal direction (grid.* keys): unbiased",
       restirWith<makeGridSource>},
      {"tiles", "presampled light tiles of the power distribution (Wyman and Panteleev 2021; tiles.* keys): unbiased",
       restirWith<makeTileSource>},
  };
  return all;
}
}  // namespace

const std::vector<CandidateSourceEntry>& candidateSources() { return entries(); }

void registerCandidateSource(CandidateSourceEntry entry) {
  for (const auto& e : entries())
    if (e.name == entry.name) throw std::logic_error("candidate source '" + entry.name + "' is already registered");
  entries().push_back(std::move(entry));
}

std::unique_ptr<Estimator> makeWithCandidateSource(const RenderContext& ctx, const RestirOptions& opt, Params& params,
                                                   const std::string& defaultSource) {
  std::vector<std::string> names;
  for (const auto& e : entries()) names.push_back(e.name);
  const std::string name = params.getString("candidates.source", defaultSource, names);
  for (const auto& e : entries())
    if (e.name == name) return e.make(ctx, opt, params);
  throw InputError("unknown candidate source '" + name + "'");  // getString has checked the choices
}

}  // namespace restir
