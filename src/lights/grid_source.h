// `candidates.source=grid`: a world-space grid of candidate distributions (the role of ReGIR,
// Boksansky et al. 2021, and RTXDI's world-space light grids), built from the light tree.
// Each cell of side `grid.cell`, for each of six normal directions (the normal's major axis),
// gets a cut of `grid.cut` nodes of the light tree, refined for the whole cell: importance
// bounds what a node can send to any point of the cell with any normal of the direction's
// cone, so it is zero only where no emitter of the node can light any point of the cell. A
// candidate takes a cut node from the cell's alias table, then an emitter of it uniformly.
//
// Cells are made when a shading point first falls in them, in a per-thread cache (direct-mapped
// by cell); a cell's distribution is a function of the cell alone, so the image does not
// depend on the cache. Unbiased; exact pmf for every emitter.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "accel/ray_tracer.h"
#include "core/params.h"
#include "core/sampling.h"
#include "lights/candidate_source.h"
#include "lights/light_tree.h"

namespace restir {

class GridSource {
 public:
  /// One cell and normal direction's distribution.
  struct Cell {
    int32_t i = 0, j = 0, k = 0;
    int32_t direction = -1;  // 0..5 (+x, -x, +y, -y, +z, -z); -1: empty
    LightCut cut;
    AliasTable alias;  // over the cut's nodes, by their probability
  };
  struct Local {
    const Cell* cell = nullptr;
  };
  static constexpr uint32_t kCacheCells = 1024;
  struct Scratch {
    std::vector<Cell> cells = std::vector<Cell>(kCacheCells);
    std::vector<std::pair<float, uint32_t>> heap;
    uint64_t built = 0;    // cells made (cache misses)
    uint64_t buildNs = 0;  // time spent making them
  };
  /// `cell`: the cells' side (world units; <= 0: the emitters' bounds' diagonal / 128).
  GridSource(const EmitterSet& set, double cell, int cut);

  Local prepare(const SurfacePoint& sp, Scratch& s) const;
  void sampleBlock(const Local& l, uint32_t i0, uint32_t M, const float* u, int n, uint32_t* emitter, float* pmf) const;
  void sampleBlockWords(const Local& l, uint32_t, uint32_t, const uint64_t* words, int n, uint32_t* emitter,
                        float* pmf) const;
  float pmf(const Local& l, uint32_t e, uint32_t) const;
  nlohmann::json stats(std::span<const Scratch* const> scratches) const;

  double cellSize() const { return cell_; }

 private:
  void build(Cell& c, std::vector<std::pair<float, uint32_t>>& heap) const;
  LightTree tree_;
  double cell_;
  int cutSize_;
};
static_assert(CandidateSource<GridSource>);

/// The source `candidates.source=grid` names, from its keys (grid.cell, grid.cut).
GridSource makeGridSource(const EmitterSet& set, const RayTracer& tracer, Params& params);

}  // namespace restir
