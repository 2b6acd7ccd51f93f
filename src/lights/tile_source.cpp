#include "lights/tile_source.h"

#include <tbb/parallel_for.h>

#include <algorithm>

#include "core/math.h"

namespace restir {

TileSource::TileSource(const EmitterSet& set, EmitterSelector::Kind from, uint32_t tiles, uint32_t size, double cell)
    : set_(&set),
      from_(from),
      selector_(set, from),
      tiles_(tiles),
      size_(size),
      entries_(size_t(tiles) * size),
      pmfs_(entries_.size()) {
  for (uint32_t e = 0; e < uint32_t(set.size()); ++e) full_ &= selector_.pmf(e) > 0;
  hasEmitters_ = !set.empty();
  if (!(cell > 0)) {
    Box b;
    for (const Emitter& e : set.emitters) b.extend(e.p0), b.extend(e.p0 + e.e1), b.extend(e.p0 + e.e2);
    cell = b.empty() ? 1.0 : std::max(1e-6, double(length(b.diagonal())) / 16.0);
  }
  cellOf_ = GridCells(cell);
  beginFrame(FrameKey(0, 0));  // valid tiles before the first frame's
}

void TileSource::beginFrame(FrameKey frame) {
  frame_ = frame, frameKey_ = frame.key;
  if (!hasEmitters_) return;  // nothing to draw (the estimator renders nothing)
  tbb::parallel_for(uint32_t(0), tiles_, [&](uint32_t t) {
    // Entries i.i.d. from p; a stream no pixel's draws use.
    Sampler rng(frame, t, streamSlot(0, Stream::Tiles));
    float u[64];
    for (uint32_t j0 = 0; j0 < size_; j0 += 64) {
      const int n = int(std::min(64u, size_ - j0));
      for (int j = 0; j < n; ++j) u[j] = rng.next();
      selector_.sampleBlock(u, n, &entries_[size_t(t) * size_ + j0], &pmfs_[size_t(t) * size_ + j0]);
    }
  });
}

void TileSource::update() {
  selector_ = EmitterSelector(*set_, from_);
  full_ = true;
  for (uint32_t e = 0; e < uint32_t(set_->size()); ++e) full_ &= selector_.pmf(e) > 0;
  beginFrame(frame_);
}

TileSource::Local TileSource::prepare(const SurfacePoint& sp, Scratch&) const {
  // The tile of x's grid cell this frame: a function of (frame, cell) only.
  const uint32_t h = gridHash(cellOf_(sp.x.x), cellOf_(sp.x.y), cellOf_(sp.x.z));
  return {uint32_t(mix64(frameKey_ ^ h) % tiles_)};
}

TileSource makeTileSource(const EmitterSet& set, const RayTracer&, Params& params) {
  const std::string from = params.getString("tiles.from", "power", {"power", "uniform"});
  return TileSource(set, from == "power" ? EmitterSelector::Kind::Power : EmitterSelector::Kind::Uniform,
                    uint32_t(params.getInt("tiles.count", 128, 1, 65536)),
                    uint32_t(params.getInt("tiles.size", 1024, 1, 1 << 20)),
                    params.getFloat("tiles.cell", 0.0, 0.0, 1e30));
}

}  // namespace restir
