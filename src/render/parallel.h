// The one parallel loop: tiles of the image in parallel (TBB), each pixel independent; and
// parallelFor, the one entry to TBB's loops.
// Thread count is set once with setThreadCount (tbb::global_control); results never depend on it.
#pragma once
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>

namespace restir {

void setThreadCount(int threads);  // <= 0: all hardware threads
int threadCount();

/// For tests of determinism: forEachTile cuts its tiles with TBB's simple partitioner down to
/// at most `blocks` 4 x 4 blocks a side (another schedule than the default's); 0, the default:
/// TBB's auto partitioner.
void setTileGrain(int blocks);
int tileGrain();

#if defined(__SANITIZE_THREAD__)
#define RESTIR_TSAN_JOIN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define RESTIR_TSAN_JOIN 1
#endif
#endif

/// tbb::parallel_for(range, body), the project's only way into TBB's loops. ThreadSanitizer
/// builds make the loop's join visible: TBB waits for the tasks inside libtbb, which is not
/// instrumented, so without this TSan sees no happens-before edge from a task's writes to the
/// caller's reads after the loop (it reports them whenever the task's stack has left its
/// history, where the libtbb suppression cannot match). Each task ends with a release on one
/// atomic that the caller acquires after the loop. Other builds run tbb::parallel_for as is.
/// A partitioner, where given, is passed on.
template <class Range, class Body, class... Partitioner>
void parallelFor(const Range& range, const Body& body, const Partitioner&... partitioner) {
#ifdef RESTIR_TSAN_JOIN
  std::atomic<int> done{0};
  tbb::parallel_for(
      range,
      [&](const Range& r) {
        body(r);
        done.fetch_add(1, std::memory_order_acq_rel);
      },
      partitioner...);
  (void)done.load(std::memory_order_acquire);
#else
  tbb::parallel_for(range, body, partitioner...);
#endif
}

/// Calls fn(x0, y0, x1, y1) for tiles [x0, x1) x [y0, y1) covering a width x height image, in
/// parallel. The tiles are made of whole blocks of the image's fixed 4 x 4 grid (x0 and y0
/// multiples of 4), so however TBB's auto partitioner cuts them (differently from run to run,
/// as threads steal work) every block of forEachBlock, and so every Embree packet, holds the
/// same pixels: at a tie (a shared edge, coplanar faces) the triangle a packet's ray hits can
/// depend on the rays that travel with it, and an image must not depend on the schedule. No
/// side of 4 blocks or fewer is cut; the auto partitioner's tiles measured faster than fixed
/// 16 x 16, 32 x 32 or 64 x 64 ones (primary rays and every reuse pass).
template <class Fn>
void forEachTile(int width, int height, Fn&& fn) {
  const int blockCols = (width + 3) / 4, blockRows = (height + 3) / 4;
  auto tile = [&](const tbb::blocked_range2d<int>& r) {
    fn(4 * r.cols().begin(), 4 * r.rows().begin(), std::min(4 * r.cols().end(), width),
       std::min(4 * r.rows().end(), height));
  };
  if (const int grain = tileGrain(); grain > 0)
    parallelFor(tbb::blocked_range2d<int>(0, blockRows, grain, 0, blockCols, grain), tile, tbb::simple_partitioner());
  else
    parallelFor(tbb::blocked_range2d<int>(0, blockRows, 4, 0, blockCols, 4), tile);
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
