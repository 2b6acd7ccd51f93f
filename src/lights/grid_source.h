// `candidates.source=grid`: a world-space grid of candidate distributions (the role of ReGIR,
// Boksansky et al. 2021, and RTXDI's world-space light grids), built from the light tree.
// Each cell of side `grid.cell`, for each of six normal directions (the normal's major axis),
// gets a cut of `grid.cut` nodes of the light tree, refined for the whole cell: importance
// bounds what a node can send to any point of the cell with any normal of the direction's
// cone, so it is zero only where no emitter of the node can light any point of the cell. A
// candidate takes a cut node from the cell's alias table, then an emitter of it uniformly.
//
// Cells are made when a shading point first falls in them and kept (the scene is static); a
// cell's distribution is a function of the cell alone, so the image does not depend on which
// thread made it or when. Unbiased; exact pmf for every emitter.
#pragma once
#include <cstdint>
#include <memory>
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
  /// A cell and normal direction (0..5: +x, -x, +y, -y, +z, -z).
  struct CellKey {
    int32_t i, j, k, direction;
    bool operator==(const CellKey&) const = default;
  };
  /// One cell and direction's distribution.
  struct Cell {
    LightCut cut;
    AliasTable alias;  // over the cut's nodes, by their probability
  };
  struct Local {
    const Cell* cell = nullptr;
  };
  static constexpr uint32_t kFrontCells = 4096;
  /// Per thread: a direct-mapped front cache of the shared cells.
  struct Scratch {
    struct Front {
      CellKey key{0, 0, 0, -1};
      const Cell* cell = nullptr;
    };
    std::vector<Front> front = std::vector<Front>(kFrontCells);
    LightCut::Heap heap;
    uint64_t built = 0;    // cells this thread made
    uint64_t buildNs = 0;  // the time it took
  };
  /// `cell`: the cells' side (world units; <= 0: the emitters' bounds' diagonal / 128).
  GridSource(const EmitterSet& set, double cell, int cut);
  GridSource(GridSource&&) noexcept;
  ~GridSource();

  Local prepare(const SurfacePoint& sp, Scratch& s) const;
  void sampleBlock(const Local& l, uint32_t i0, uint32_t M, const float* u, int n, uint32_t* emitter, float* pmf) const;
  void sampleBlockWords(const Local& l, uint32_t, uint32_t, const uint64_t* words, int n, uint32_t* emitter,
                        float* pmf) const;
  float pmf(const Local& l, uint32_t e, uint32_t) const;
  /// Every emitter that can light a point of the cell has a positive pmf there.
  bool fullSupport() const { return true; }
  nlohmann::json stats(std::span<const Scratch* const> scratches) const;

  double cellSize() const { return cellOf_.side; }

 private:
  /// The shared cell of key, made on first use (by one thread; the others wait for it).
  const Cell& cellOf(const CellKey& key, Scratch& s) const;
  void build(const CellKey& key, Cell& c, LightCut::Heap& heap) const;
  struct Cells;  // the shared cells (a concurrent hash map), made as shading points reach them
  LightTree tree_;
  GridCells cellOf_;  // the cells, of side cellOf_.side
  int cutSize_;
  std::unique_ptr<Cells> cells_;
};
static_assert(CandidateSource<GridSource>);

/// The source `candidates.source=grid` names, from its keys (grid.cell, grid.cut).
GridSource makeGridSource(const EmitterSet& set, const RayTracer& tracer, Params& params);

}  // namespace restir
