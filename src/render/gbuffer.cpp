#include "render/gbuffer.h"

#include <algorithm>
#include <limits>

#include "accel/ray_tracer.h"
#include "core/rng.h"
#include "render/parallel.h"
#include "scene/scene.h"

namespace restir {

SurfacePoint surfaceAt(const Scene& s, uint32_t prim, float u, float v, Vec3 org, Vec3 dir, float t, Vec3* Le) {
  SurfacePoint sp;
  if (Le) *Le = Vec3(0.0f);
  const Triangle& tri = s.triangles[prim];
  Vec3 p0 = s.positions[tri.v[0]], p1 = s.positions[tri.v[1]], p2 = s.positions[tri.v[2]];
  Vec3 ng = cross(p1 - p0, p2 - p0);
  float len = length(ng);
  if (!(len > 0)) return sp;  // degenerate triangle: treat as a miss
  ng = ng / len;
  sp.valid = true;
  sp.x = p0 + (p1 - p0) * u + (p2 - p0) * v;
  bool front = dot(ng, dir) < 0;
  sp.n = front ? ng : -ng;
  const Material& m = s.materials[tri.material];
  sp.albedo = m.albedo;
  if (m.albedoTexture >= 0 && !s.uvs.empty()) {
    Vec2 t0 = s.uvs[tri.v[0]], t1 = s.uvs[tri.v[1]], t2 = s.uvs[tri.v[2]];
    Vec2 uv{t0.x + (t1.x - t0.x) * u + (t2.x - t0.x) * v, t0.y + (t1.y - t0.y) * u + (t2.y - t0.y) * v};
    sp.albedo = sp.albedo * s.textures[size_t(m.albedoTexture)].lookup(m.textureUv(uv));
  }
  if (Le && m.emissive() && (front || m.twoSided)) *Le = m.emission;
  sp.depth = t * length(dir);
  (void)org;
  return sp;
}

void tracePrimary(const Scene& scene, const RayTracer& tracer, const Camera& camera, uint64_t seed, uint32_t frame,
                  uint32_t sample, bool jitter, GBuffer& out) {
  out.resize(camera.width, camera.height);
  out.camera = CameraModel(camera);
  const Vec3 org = out.camera.origin();
  const FrameKey frameKey(seed, frame);
  // Blocks of 4 x 4 pixels, one Embree packet each.
  forEachBlock(out.width, out.height, [&](int x0, int y0, int x1, int y1) {
    size_t pixel[16];
    Vec3 dir[16];
    Hit hit[16];
    int count = 0;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        size_t p = size_t(y) * size_t(out.width) + size_t(x);
        Sampler rng(frameKey, p, streamSlot(sample, Stream::Primary));
        float jx = jitter ? rng.next() : 0.5f, jy = jitter ? rng.next() : 0.5f;
        pixel[count] = p;
        dir[count++] = out.camera.direction(float(x) + jx, float(y) + jy);
      }
    tracer.intersect16(org, dir, count, hit);
    for (int i = 0; i < count; ++i) {
      const Hit& h = hit[i];
      Vec3& Le = out.emitted[pixel[i]] = Vec3(0.0f);
      const SurfacePoint& sp = out.points[pixel[i]] =
          h.valid() ? surfaceAt(scene, h.prim, h.u, h.v, org, dir[i], h.t, &Le) : SurfacePoint{};
      out.keys[pixel[i]] = {sp.n, sp.valid ? sp.depth : std::numeric_limits<float>::quiet_NaN()};
    }
  });
}

}  // namespace restir
