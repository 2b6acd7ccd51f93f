// The benchmark's limit run: only the work no estimator can avoid, in a tight loop over the
// same pixels: the primary rays, the same number of shadow rays and other closest-hit rays,
// and the same number of target-function evaluations (on fixed emitter samples), each in its
// fastest form (camera and shadow rays in Embree packets, targets in batches). The rays and
// evaluations beyond the primary rays are shared out over the surface pixels (those whose
// primary ray finds a surface, the only ones where a frame does such work), so that a limit
// frame does exactly the counted work of the frame it stands for.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/counters.h"
#include "render/frame_loop.h"

namespace restir {

class LimitRun {
 public:
  /// Memory it holds per pixel (ranks and shares), for memory estimates.
  static constexpr size_t kBytesPerPixel = sizeof(uint32_t) + 3 * sizeof(uint32_t);
  /// Finds the surface pixels of `camera` (one untimed pass of primary rays).
  LimitRun(const RenderContext& ctx, const Camera& camera);
  /// Wall time in ms of one limit frame doing the work `perFrame`: its closest-hit rays (the
  /// primary rays, one per pixel, and the rest), shadow rays and target evaluations. Surface
  /// pixel r (in pixel order) does share(E, r) = floor((r + 1) m) - floor(r m), m = E / N, of
  /// each count E beyond the primary rays: the shares of the N surface pixels add up to E
  /// (to E - 1 where m's rounding makes N m fall just short of it). The shares are worked out
  /// before the timed loop.
  double run(const WorkCounters& perFrame);

 private:
  struct Shares {
    uint32_t targets = 0, shadows = 0, closest = 0;
  };
  static_assert(kBytesPerPixel == sizeof(uint32_t) + sizeof(Shares));
  const RenderContext& ctx_;
  Camera camera_;
  std::vector<uint32_t> rank_;  // rank of each surface pixel among them, in pixel order
  uint64_t surface_ = 0;
  std::vector<Shares> shares_;  // per pixel, for the next timed loop
  std::vector<float> sink_;     // per 4 x 4 block: what the timed loop computed (kept from the optimiser)
};

}  // namespace restir
