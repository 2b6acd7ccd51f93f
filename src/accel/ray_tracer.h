// The only interface to Embree for scene rays. Built once per scene; queries are thread-safe.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "core/math.h"

namespace restir {

struct Scene;

/// Closest hit: `prim` is the triangle index, (u, v) the barycentrics of vertices 1 and 2.
struct Hit {
  float t = kInf;
  uint32_t prim = UINT32_MAX;
  float u = 0, v = 0;
  bool valid() const { return prim != UINT32_MAX; }
};

class RayTracer {
 public:
  /// Builds Embree's BVH over every triangle of `scene` (the scene must outlive the tracer).
  /// An animated scene's moving meshes are Embree instances of their own BVHs, over a static
  /// one: update() moves them.
  explicit RayTracer(const Scene& scene);
  /// The same over the triangles t with keep[t] != 0 alone (keep: one entry per triangle of
  /// `scene`; empty keeps all), such as a tracer over the emitters only; hits name the scene's
  /// triangle indices, and update() moves its moving meshes as above.
  RayTracer(const Scene& scene, const std::vector<char>& keep);
  /// Sets every instance's transform to its animation's current pose and recommits the top
  /// level (nothing for a static scene). Returns the milliseconds spent.
  double update(const Scene& scene);
  ~RayTracer();
  RayTracer(const RayTracer&) = delete;
  RayTracer& operator=(const RayTracer&) = delete;

  /// Closest hit along org + t dir, t in (tmin, tmax); dir need not be unit length.
  Hit intersect(Vec3 org, Vec3 dir, float tmin = 0.0f, float tmax = kInf) const;
  /// intersect() for up to 16 rays from one origin as one Embree packet (coherent rays, such as
  /// a block of camera rays, traverse faster together): out[i] for dir[i], i < count.
  void intersect16(Vec3 org, const Vec3* dir, int count, Hit* out) const;
  /// True when anything blocks org + t dir for t in (tmin, tmax).
  bool occluded(Vec3 org, Vec3 dir, float tmin, float tmax) const;
  /// True when anything blocks the way from org to a hit at t along dir (the hit's own surface
  /// left out: t shortened as visible() shortens its segments).
  bool occludedBefore(Vec3 org, Vec3 dir, float t) const;
  /// Mutual visibility of surface points x (normal nx) and y (normal ny): the segment is
  /// shortened at both ends by the scene's offset epsilon along the normals.
  bool visible(Vec3 x, Vec3 nx, Vec3 y, Vec3 ny) const;
  /// visible() for up to 16 point pairs as one Embree packet: vis[i] for (x[i], y[i]).
  void visible16(const Vec3* x, const Vec3* nx, const Vec3* y, const Vec3* ny, int count, bool* vis) const;
  /// Offset for ray origins, scaled to the scene's size.
  float epsilon() const { return eps_; }
  double buildMs() const { return buildMs_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  float eps_ = 1e-4f;
  double buildMs_ = 0;
};

/// Embree point queries over a set of axis-aligned boxes (the light BVH), in one of three
/// forms that give the same answers: built once (flat), flat and refittable (refit()), or two
/// levels (move()): a BVH per group of boxes in the group's own space, built once, under a
/// top level over the groups' instances.
class BoxQuery {
 public:
  /// Flat; `refittable`: built so that refit() can move the boxes.
  explicit BoxQuery(const std::vector<Box>& boxes, bool refittable = false);
  /// Two levels: group g holds boxes ids[g][i], whose bounds in the group's own space are
  /// local[g][i] (each must contain its world box mapped back, at every pose the group takes);
  /// toWorld[g] is the group's pose, `boxes` the boxes in world space, the exact test.
  BoxQuery(const std::vector<Box>& boxes, const std::vector<std::vector<uint32_t>>& ids,
           const std::vector<std::vector<Box>>& local, const std::vector<Affine>& toWorld);
  /// Flat and refittable: the same number of boxes at new places (Embree refits its BVH).
  void refit(const std::vector<Box>& boxes);
  /// Two levels: new world boxes and group poses (only the top level is rebuilt).
  void move(const std::vector<Box>& boxes, const std::vector<Affine>& toWorld);
  ~BoxQuery();
  BoxQuery(const BoxQuery&) = delete;
  BoxQuery& operator=(const BoxQuery&) = delete;
  /// Appends to `out` the index of every box that contains p, each exactly once.
  void query(Vec3 p, std::vector<uint32_t>& out) const;
  /// Appends to `out` the index of every box that overlaps `region` (closed boxes: touching
  /// counts), each exactly once. A superset of query(p) for every p in region.
  void queryRegion(const Box& region, std::vector<uint32_t>& out) const;
  /// The cells of the occupancy grid that answers query() for points in no box without Embree
  /// (flat forms, where small boxes leave most cells empty; 0: none).
  size_t occupancyCells() const;
  double buildMs() const { return buildMs_; }

  struct Impl;  // public for the query callbacks

 private:
  std::unique_ptr<Impl> impl_;
  double buildMs_ = 0;
};

}  // namespace restir
