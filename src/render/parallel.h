// The one parallel loop: tiles of the image in parallel (TBB), each pixel independent.
// Thread count is set once with setThreadCount (tbb::global_control); results never depend on it.
#pragma once
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace restir {

void setThreadCount(int threads);  // <= 0: all hardware threads
int threadCount();

/// Calls fn(x0, y0, x1, y1) for tiles [x0, x1) x [y0, y1) (at most 16 x 16 pixels) covering a
/// width x height image, in parallel.
template <class Fn>
void forEachTile(int width, int height, Fn&& fn) {
  tbb::parallel_for(tbb::blocked_range2d<int>(0, height, 16, 0, width, 16), [&](const tbb::blocked_range2d<int>& r) {
    fn(r.cols().begin(), r.rows().begin(), r.cols().end(), r.rows().end());
  });
}

/// Calls fn(x0, y0, x1, y1) for blocks of at most 4 x 4 pixels (one Embree packet of 16 rays)
/// covering a width x height image, tiles in parallel.
template <class Fn>
void forEachBlock(int width, int height, Fn&& fn) {
  forEachTile(width, height, [&](int x0, int y0, int x1, int y1) {
    for (int by = y0; by < y1; by += 4)
      for (int bx = x0; bx < x1; bx += 4) fn(bx, by, std::min(bx + 4, x1), std::min(by + 4, y1));
  });
}

/// Calls fn(x, y) for every pixel of a width x height image, tiles in parallel.
template <class Fn>
void forEachPixel(int width, int height, Fn&& fn) {
  forEachTile(width, height, [&](int x0, int y0, int x1, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) fn(x, y);
  });
}

}  // namespace restir
