// `candidates.source=tiles`: presampled light tiles (Wyman and Panteleev 2021, as in RTXDI).
// Each frame, T tiles of S emitters are drawn from a full-support distribution p (`tiles.from`:
// power or uniform), each entry independently, with its pmf; a shading point takes its M
// candidates uniformly from one tile, the tile its grid cell (`tiles.cell`) is given this
// frame, so that neighbouring pixels read the same S emitter records, which stay in the cache,
// instead of M random records of all N.
//
// Unbiased: entry j of a tile is distributed by p, and a uniform pick among the S entries is
// then distributed by p too, so every candidate's marginal density is p. RIS with the weights
// pHat / (M p) needs only that (E[sum_i w_i f(y_i) / pHat(y_i)] = sum_i E[f(y_i) / (M p(y_i))]
// = integral of f, by linearity alone: candidates that share a tile are correlated, not
// biased), and so does reuse, whose inputs' contribution weights are unbiased each. The
// source's pmf is p's, its support full. The correlation costs variance where S is small
// against M times the pixels of a cell.
#pragma once
#include <cstdint>
#include <vector>

#include "accel/ray_tracer.h"
#include "core/params.h"
#include "lights/candidate_source.h"
#include "lights/emitters.h"

namespace restir {

class TileSource {
 public:
  struct Local {
    uint32_t tile = 0;
  };
  struct Scratch {};
  /// T tiles of S entries from the selector of kind `from`; cell <= 0: the emitters' bounding
  /// box diagonal / 16.
  TileSource(const EmitterSet& set, EmitterSelector::Kind from, uint32_t tiles, uint32_t size, double cell);

  /// Draws this frame's tiles (entry j of tile t from the stream (frame, t, Stream::Tiles)).
  void beginFrame(FrameKey frame);
  /// The emitters moved: p anew from their records (the cells stay), and this frame's tiles
  /// redrawn from it.
  void update();
  Local prepare(const SurfacePoint& sp, Scratch&) const;
  void sampleBlock(const Local& l, uint32_t, uint32_t, const float* u, int n, uint32_t* emitter, float* pmf) const {
    const uint32_t* e = &entries_[size_t(l.tile) * size_];
    const float* p = &pmfs_[size_t(l.tile) * size_];
    for (int j = 0; j < n; ++j) {
      const uint32_t k = std::min(uint32_t(u[j] * float(size_)), size_ - 1);
      emitter[j] = e[k], pmf[j] = p[k];
    }
  }
  /// p(e), the marginal pmf of every candidate.
  float pmf(const Local&, uint32_t e, uint32_t) const { return selector_.pmf(e); }
  bool fullSupport() const { return full_; }

 private:
  const EmitterSet* set_;
  EmitterSelector::Kind from_;
  EmitterSelector selector_;
  bool full_ = true, hasEmitters_ = false;
  uint32_t tiles_, size_;
  GridCells cellOf_;                 // x's cell, whose tile it draws from
  FrameKey frame_ = FrameKey(0, 0);  // the last beginFrame's
  uint64_t frameKey_ = 0;
  std::vector<uint32_t> entries_;  // tile t's entries at [t * size_, (t + 1) * size_)
  std::vector<float> pmfs_;
};
static_assert(CandidateSource<TileSource>);

/// The source of the `tiles.*` keys: tiles.count (T, 128), tiles.size (S, 1024), tiles.from
/// (power), tiles.cell (0: the emitters' box diagonal / 16).
TileSource makeTileSource(const EmitterSet& set, const RayTracer& tracer, Params& params);

}  // namespace restir
