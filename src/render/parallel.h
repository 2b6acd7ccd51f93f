// The one parallel loop: tiles of the image in parallel (TBB), each pixel independent.
// Thread count is set once with setThreadCount (tbb::global_control); results never depend on it.
#pragma once
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

namespace restir {

void setThreadCount(int threads);  // <= 0: all hardware threads
int threadCount();

/// Calls fn(x, y) for every pixel of a width x height image, 16x16 tiles in parallel.
template <class Fn>
void forEachPixel(int width, int height, Fn&& fn) {
  tbb::parallel_for(tbb::blocked_range2d<int>(0, height, 16, 0, width, 16),
                    [&](const tbb::blocked_range2d<int>& r) {
                      for (int y = r.rows().begin(); y < r.rows().end(); ++y)
                        for (int x = r.cols().begin(); x < r.cols().end(); ++x) fn(x, y);
                    });
}

}  // namespace restir
