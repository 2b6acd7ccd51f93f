// Primary visibility: the first hit of each pixel's camera ray, shared by every estimator,
// and the shading model (two-sided Lambertian receivers, triangle emitters).
#pragma once
#include <cstdint>
#include <vector>

#include "core/large_array.h"
#include "core/math.h"
#include "lights/emitters.h"
#include "render/camera_model.h"

namespace restir {

class RayTracer;
struct Scene;

/// The first hit of a pixel. `n` is the geometric normal turned towards the camera. What every
/// stage reads of it, in 44 bytes (the radiance x emits is in GBuffer::emitted, read once).
struct SurfacePoint {
  Vec3 x;
  Vec3 n;
  Vec3 albedo;      // Lambertian reflectance at x
  float depth = 0;  // distance from the camera
  bool valid = false;
};

/// What reuse's neighbour tests read of a pixel, in 16 bytes (of a SurfacePoint's 44):
/// the normal and the depth, the depth NaN where the pixel has no surface (every test fails).
struct NeighbourKey {
  Vec3 n;
  float depth;
};

struct GBuffer {
  int width = 0, height = 0;
  CameraModel camera;
  // On huge pages (large_array.h): reuse reads the neighbours' points at random.
  LargeArray<SurfacePoint> points;
  LargeArray<NeighbourKey> keys;  // keys[p] from points[p]
  std::vector<Vec3> emitted;  // radiance points[p] emits towards the camera (0 unless it is on an emitter's lit side)
  /// Sizes the arrays for a w x h image (new pages are touched now, by this thread).
  void resize(int w, int h) {
    width = w, height = h;
    points.resize(size_t(w) * size_t(h));
    keys.resize(points.size());
    emitted.resize(points.size());
  }
};

/// Traces one camera ray per pixel, jittered uniformly in the pixel from (seed, frame, pixel,
/// sample) when `jitter`, else through the pixel centre.
void tracePrimary(const Scene& scene, const RayTracer& tracer, const Camera& camera, uint64_t seed, uint32_t frame,
                  uint32_t sample, bool jitter, GBuffer& out);

/// Shading point data at a ray hit (ray direction `dir`, hit from the tracer), and in *Le (when
/// given) the radiance the point emits towards the ray's origin.
SurfacePoint surfaceAt(const Scene& scene, uint32_t prim, float u, float v, Vec3 org, Vec3 dir, float t,
                       Vec3* Le = nullptr);

/// Unshadowed contribution f_r(x) L_e(y) G(x, y) of emitter point y (area measure);
/// zero below the receiver's surface or behind a one-sided emitter.
inline Vec3 unshadowedContribution(const SurfacePoint& sp, const Emitter& e, Vec3 y) {
  // The cosines scaled by |d| (no square root): cos_x cos_y / |d|^2 = (d.n_x)(-d.n_y) / |d|^4.
  Vec3 d = y - sp.x;
  float dist2 = dot(d, d);
  if (!(dist2 > 0)) return Vec3(0.0f);
  float cosX = dot(sp.n, d);
  float cosY = -dot(e.n, d);
  if (e.twoSided()) cosY = std::fabs(cosY);
  if (cosX <= 0 || cosY <= 0) return Vec3(0.0f);
  float invDist2 = 1.0f / dist2;
  return sp.albedo * e.Le * (kInvPi * cosX * cosY * invDist2 * invDist2);
}

/// Seed-independent stream tags: each stage draws from its own sample slot (the values are
/// fixed: images are a function of them).
enum class Stream : uint32_t { Primary = 0, Light = 1, Candidates = 3, Temporal = 4, Spatial = 5, Tiles = 6 };
inline uint32_t streamSlot(uint32_t sample, Stream s) { return sample * 16u + uint32_t(s); }
/// The slot of spatial reuse pass `pass` (0-based, below 16): the first pass's is
/// Stream::Spatial's, so that one pass draws what it always drew; a later one adds pass << 28,
/// distinct from every slot of streamSlot for fewer than 2^24 samples per pixel.
inline uint32_t spatialPassSlot(uint32_t sample, uint32_t pass) {
  return streamSlot(sample, Stream::Spatial) + (pass << 28);
}

}  // namespace restir
