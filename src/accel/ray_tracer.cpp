#include "accel/ray_tracer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "core/counters.h"
#include "scene/scene.h"

namespace restir {

namespace {
void embreeError(void*, RTCError code, const char* str) {
  throw std::runtime_error(std::string("Embree error ") + std::to_string(int(code)) + ": " + (str ? str : ""));
}

/// The process's one Embree device, made with the configuration in RESTIR_EMBREE_CONFIG if
/// set (Embree's device options, e.g. `threads=1,verbose=1`).
RTCDevice sharedDevice() {
  static RTCDevice device = [] {
    const char* env = std::getenv("RESTIR_EMBREE_CONFIG");
    const char* config = env && *env ? env : nullptr;
    RTCDevice d = rtcNewDevice(config);
    if (!d)
      throw std::runtime_error(std::string("Embree: cannot create a device") +
                               (config ? std::string(" with RESTIR_EMBREE_CONFIG=") + config : ""));
    rtcSetDeviceErrorFunction(d, embreeError, nullptr);
    return d;
  }();
  return device;
}

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

struct RayTracer::Impl {
  RTCScene scene = nullptr;
  // Geometry 0 holds the static triangles (the scene's triangle staticTriangle[primID], or
  // primID where that is empty); animated scenes add geometry 1 + k, the instance of animation
  // k over its own BVH in `meshes` (the scene's triangle meshTriangle[k][primID], or
  // firstTriangle[k] + primID where that is empty).
  bool instanced = false;
  std::vector<uint32_t> staticTriangle, firstTriangle;
  std::vector<std::vector<uint32_t>> meshTriangle;
  std::vector<RTCScene> meshes;
  std::vector<RTCGeometry> instances;
  /// The scene's triangle index of a hit.
  uint32_t triangle(unsigned instID, unsigned primID) const {
    if (instID == RTC_INVALID_GEOMETRY_ID) return staticTriangle.empty() ? primID : staticTriangle[primID];
    const std::vector<uint32_t>& m = meshTriangle[instID - 1];
    return m.empty() ? firstTriangle[instID - 1] + primID : m[primID];
  }
};

namespace {
/// A triangle geometry over vertices `positions` and the triangles `tris` (vertex indices less
/// `firstVertex`), committed.
template <class Tris>
RTCGeometry triangleGeometry(RTCDevice device, const Vec3* positions, size_t vertexCount, const Tris& tris,
                             size_t count, uint32_t firstVertex) {
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), vertexCount));
  for (size_t i = 0; i < vertexCount; ++i) {
    vb[3 * i] = positions[i].x;
    vb[3 * i + 1] = positions[i].y;
    vb[3 * i + 2] = positions[i].z;
  }
  auto* ib = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), count));
  for (size_t i = 0; i < count; ++i)
    for (int k = 0; k < 3; ++k) ib[3 * i + k] = tris(i).v[k] - firstVertex;
  rtcCommitGeometry(geom);
  return geom;
}

void setTransform(RTCGeometry instance, const Affine& a) {
  rtcSetGeometryTransform(instance, 0, RTC_FORMAT_FLOAT3X4_ROW_MAJOR, &a.m[0][0]);
  rtcCommitGeometry(instance);
}
}  // namespace

RayTracer::RayTracer(const Scene& s) : RayTracer(s, std::vector<char>{}) {}

RayTracer::RayTracer(const Scene& s, const std::vector<char>& keep) : impl_(std::make_unique<Impl>()) {
  auto t0 = std::chrono::steady_clock::now();
  RTCDevice device = sharedDevice();
  Impl& m = *impl_;
  m.scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(m.scene, RTC_BUILD_QUALITY_MEDIUM);
  const bool all = keep.empty();
  auto kept = [&](uint32_t t) { return all || keep[t] != 0; };
  // 1. The static triangles, geometry 0 (possibly empty).
  std::vector<char> moving(s.triangles.size(), 0);
  for (const Animation& a : s.animations)
    std::fill(moving.begin() + a.firstTriangle, moving.begin() + a.firstTriangle + a.triangleCount, 1);
  if (s.animated() || !all)
    for (uint32_t t = 0; t < s.triangles.size(); ++t)
      if (!moving[t] && kept(t)) m.staticTriangle.push_back(t);
  const size_t staticCount = s.animated() || !all ? m.staticTriangle.size() : s.triangles.size();
  if (staticCount > 0 || s.animated()) {
    RTCGeometry stat = triangleGeometry(
        device, s.positions.data(), s.positions.size(),
        [&](size_t i) -> const Triangle& { return s.triangles[m.staticTriangle.empty() ? i : m.staticTriangle[i]]; },
        staticCount, 0);
    rtcAttachGeometryByID(m.scene, stat, 0);
    rtcReleaseGeometry(stat);
  }
  // 2. Each animation's mesh in its own space, instanced with its current pose.
  m.instanced = s.animated();
  if (m.instanced) rtcSetSceneFlags(m.scene, RTC_SCENE_FLAG_DYNAMIC);
  for (size_t k = 0; k < s.animations.size(); ++k) {
    const Animation& a = s.animations[k];
    std::vector<uint32_t> tris;
    if (!all)
      for (uint32_t t = a.firstTriangle; t < a.firstTriangle + a.triangleCount; ++t)
        if (kept(t)) tris.push_back(t);
    RTCScene mesh = rtcNewScene(device);
    rtcSetSceneBuildQuality(mesh, RTC_BUILD_QUALITY_MEDIUM);
    const size_t count = all ? a.triangleCount : tris.size();
    if (count > 0) {
      RTCGeometry geom = triangleGeometry(
          device, a.local.data(), a.local.size(),
          [&](size_t i) -> const Triangle& { return s.triangles[all ? a.firstTriangle + i : tris[i]]; }, count,
          a.firstVertex);
      rtcAttachGeometry(mesh, geom);
      rtcReleaseGeometry(geom);
    }
    rtcCommitScene(mesh);
    RTCGeometry inst = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, mesh);
    setTransform(inst, a.current);
    rtcAttachGeometryByID(m.scene, inst, unsigned(k + 1));
    m.meshes.push_back(mesh);
    m.instances.push_back(inst);
    m.firstTriangle.push_back(a.firstTriangle);
    m.meshTriangle.push_back(std::move(tris));
  }
  rtcCommitScene(impl_->scene);
  Box b = s.bounds();
  float extent =
      b.empty() ? 1.0f : std::max(maxComponent(vmax(vmax(b.hi, -b.hi), vmax(b.lo, -b.lo))), length(b.diagonal()));
  eps_ = std::max(1e-7f, 2e-6f * extent);
  buildMs_ = msSince(t0);
}

RayTracer::~RayTracer() {
  if (!impl_) return;
  for (RTCGeometry g : impl_->instances) rtcReleaseGeometry(g);
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  for (RTCScene m : impl_->meshes) rtcReleaseScene(m);
}

double RayTracer::update(const Scene& s) {
  if (!impl_->instanced) return 0.0;
  auto t0 = std::chrono::steady_clock::now();
  for (size_t k = 0; k < impl_->instances.size(); ++k) setTransform(impl_->instances[k], s.animations[k].current);
  rtcCommitScene(impl_->scene);
  return msSince(t0);
}

Hit RayTracer::intersect(Vec3 o, Vec3 d, float tmin, float tmax) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray.org_x = o.x;
  rh.ray.org_y = o.y;
  rh.ray.org_z = o.z;
  rh.ray.dir_x = d.x;
  rh.ray.dir_y = d.y;
  rh.ray.dir_z = d.z;
  rh.ray.tnear = tmin;
  rh.ray.tfar = tmax;
  rh.ray.time = 0;
  rh.ray.mask = 0xffffffffu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &ctx, &rh);
  ++localCounters().closestRays;
  Hit h;
  if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
    h.t = rh.ray.tfar;
    h.prim = impl_->triangle(rh.hit.instID[0], rh.hit.primID);
    h.u = rh.hit.u;
    h.v = rh.hit.v;
  }
  return h;
}

namespace {
/// Lane i of a 16-ray packet: org + t dir for t in (0, tfar).
void setPacketRay(RTCRay16& r, int i, Vec3 o, Vec3 d, float tfar) {
  r.org_x[i] = o.x, r.org_y[i] = o.y, r.org_z[i] = o.z;
  r.dir_x[i] = d.x, r.dir_y[i] = d.y, r.dir_z[i] = d.z;
  r.tnear[i] = 0.0f;
  r.tfar[i] = tfar;
  r.time[i] = 0;
  r.mask[i] = 0xffffffffu;
  r.id[i] = unsigned(i);
  r.flags[i] = 0;
}
}  // namespace

void RayTracer::intersect16(Vec3 o, const Vec3* d, int count, Hit* out) const {
  if (count <= 0) return;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  alignas(64) int valid[16];
  for (int i = 0; i < 16; ++i) {
    valid[i] = i < count ? -1 : 0;
    setPacketRay(rh.ray, i, o, i < count ? d[i] : Vec3(0.0f, 0.0f, 1.0f), kInf);
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(valid, impl_->scene, &ctx, &rh);
  localCounters().closestRays += uint64_t(count);
  for (int i = 0; i < count; ++i) {
    out[i] = Hit{};
    if (rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID) {
      out[i].t = rh.ray.tfar[i];
      out[i].prim = impl_->triangle(rh.hit.instID[0][i], rh.hit.primID[i]);
      out[i].u = rh.hit.u[i];
      out[i].v = rh.hit.v[i];
    }
  }
}

bool RayTracer::occluded(Vec3 o, Vec3 d, float tmin, float tmax) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r;
  r.org_x = o.x;
  r.org_y = o.y;
  r.org_z = o.z;
  r.dir_x = d.x;
  r.dir_y = d.y;
  r.dir_z = d.z;
  r.tnear = tmin;
  r.tfar = tmax;
  r.time = 0;
  r.mask = 0xffffffffu;
  r.id = 0;
  r.flags = 0;
  rtcOccluded1(impl_->scene, &ctx, &r);
  ++localCounters().shadowRays;
  return r.tfar < 0.0f;
}

namespace {
/// The shadow segment of visible(): from x to y, each end moved off its surface by eps along
/// its normal, towards the other end; the ray is org + t dir for t in (0, kShadowTmax).
constexpr float kShadowTmax = 1.0f - 1e-4f;
void shadowSegment(Vec3 x, Vec3 nx, Vec3 y, Vec3 ny, float eps, Vec3& org, Vec3& dir) {
  org = x + nx * (dot(nx, y - x) >= 0 ? eps : -eps);
  Vec3 e = y + ny * (dot(ny, x - y) >= 0 ? eps : -eps);
  dir = e - org;
}
}  // namespace

bool RayTracer::occludedBefore(Vec3 o, Vec3 d, float t) const { return occluded(o, d, 0.0f, t * kShadowTmax); }

bool RayTracer::visible(Vec3 x, Vec3 nx, Vec3 y, Vec3 ny) const {
  Vec3 o, d;
  shadowSegment(x, nx, y, ny, eps_, o, d);
  return !occluded(o, d, 0.0f, kShadowTmax);
}

void RayTracer::visible16(const Vec3* x, const Vec3* nx, const Vec3* y, const Vec3* ny, int count, bool* vis) const {
  if (count <= 0) return;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  alignas(64) RTCRay16 r;
  alignas(64) int valid[16];
  for (int i = 0; i < 16; ++i) {
    Vec3 o(0.0f), d(0.0f, 0.0f, 1.0f);
    if (i < count) shadowSegment(x[i], nx[i], y[i], ny[i], eps_, o, d);
    valid[i] = i < count ? -1 : 0;
    setPacketRay(r, i, o, d, kShadowTmax);
  }
  rtcOccluded16(valid, impl_->scene, &ctx, &r);
  localCounters().shadowRays += uint64_t(count);
  for (int i = 0; i < count; ++i) vis[i] = !(r.tfar[i] < 0.0f);
}

// ---------------------------------------------------------------------------------------------
// Point queries over boxes: a user geometry whose bounds are the boxes.

namespace {
/// A conservative test in front of the point queries: one bit per cell of a grid over the
/// boxes' bounds, set where some box overlaps the cell; a point outside the bounds, or in a cell
/// without its bit, lies in no box (where small boxes leave most of the space empty, as many
/// small emitters' boxes do, most queries end here). A cell's index per axis is
/// clamp(floor((v - lo) s)), monotonic in v, so a point inside a box (lo_b <= v <= hi_b) falls
/// between the cells of the box's corners, which the box marked.
class Occupancy {
 public:
  /// Over `boxes`: at most kMaxCells cells over their bounds; off (holds() always true) where the
  /// boxes would mark too many cells even at the coarsest grid, the bounds are not finite, or
  /// the bits would be mostly set.
  void build(const std::vector<Box>& boxes) {
    bits_.clear();
    bounds_ = Box();
    for (const Box& b : boxes) bounds_.extend(b);
    const Vec3 extent = bounds_.diagonal();
    const float longest = std::max({extent.x, extent.y, extent.z});
    if (bounds_.empty() || !std::isfinite(longest) || !(longest > 0)) return;
    // Cells of side `side` (flat axes counted as 1/4096 of the longest), coarser by 2 per axis
    // while there are more than kMaxCells, or (at most kCoarsenings times) while the boxes would
    // mark more than kMarksPerBox cells each on average.
    auto atLeast = [&](float e) { return std::max(e, longest / 4096); };
    float side = std::cbrt(atLeast(extent.x) * atLeast(extent.y) * atLeast(extent.z) / float(kMaxCells));
    for (int coarsened = 0;; side *= 2) {
      for (int a = 0; a < 3; ++a) {
        n_[a] = int(std::clamp(std::ceil(extent[a] / side), 1.0f, float(kMaxAxisCells)));
        scale_[a] = extent[a] > 0 ? float(n_[a]) / extent[a] : 0.0f;
      }
      if (uint64_t(n_[0]) * uint64_t(n_[1]) * uint64_t(n_[2]) > kMaxCells) continue;
      uint64_t marks = 0;
      for (const Box& b : boxes) marks += b.empty() ? 0 : cellsOf(b).count();
      if (marks <= kMarksPerBox * boxes.size()) break;
      if (++coarsened > kCoarsenings) return;
    }
    const size_t cells = size_t(n_[0]) * size_t(n_[1]) * size_t(n_[2]);
    bits_.assign((cells + 63) / 64, 0);
    for (const Box& b : boxes) {
      if (b.empty()) continue;  // holds no point
      const Cells c = cellsOf(b);
      for (int k = c.lo[2]; k <= c.hi[2]; ++k)
        for (int j = c.lo[1]; j <= c.hi[1]; ++j)
          for (int i = c.lo[0]; i <= c.hi[0]; ++i) {
            const size_t at = index(i, j, k);
            bits_[at >> 6] |= uint64_t(1) << (at & 63);
          }
    }
    size_t set = 0;
    for (uint64_t w : bits_) set += size_t(__builtin_popcountll(w));
    if (2 * set > cells) bits_.clear();  // mostly full: the test would rarely spare a query
  }
  /// False only where no box contains p.
  bool holds(Vec3 p) const {
    if (bits_.empty()) return true;
    if (!bounds_.contains(p)) return false;
    const size_t at = index(cell(p.x, 0), cell(p.y, 1), cell(p.z, 2));
    return (bits_[at >> 6] >> (at & 63)) & 1;
  }
  size_t cells() const { return bits_.empty() ? 0 : size_t(n_[0]) * size_t(n_[1]) * size_t(n_[2]); }

 private:
  static constexpr size_t kMaxCells = size_t(1) << 24;  // 2 MB of bits
  static constexpr int kMaxAxisCells = 1 << 16;
  static constexpr uint64_t kMarksPerBox = 64;
  static constexpr int kCoarsenings = 3;
  struct Cells {
    int lo[3], hi[3];
    uint64_t count() const {
      return uint64_t(hi[0] - lo[0] + 1) * uint64_t(hi[1] - lo[1] + 1) * uint64_t(hi[2] - lo[2] + 1);
    }
  };
  int cell(float v, int a) const {
    const float c = std::floor((v - bounds_.lo[a]) * scale_[a]);
    return int(std::clamp(c, 0.0f, float(n_[a] - 1)));  // NaN-free: v is finite
  }
  Cells cellsOf(const Box& b) const {
    Cells c;
    for (int a = 0; a < 3; ++a) c.lo[a] = cell(b.lo[a], a), c.hi[a] = cell(b.hi[a], a);
    return c;
  }
  size_t index(int i, int j, int k) const {
    return (size_t(k) * size_t(n_[1]) + size_t(j)) * size_t(n_[0]) + size_t(i);
  }
  Box bounds_;
  int n_[3] = {1, 1, 1};
  float scale_[3] = {0, 0, 0};
  std::vector<uint64_t> bits_;
};
}  // namespace

struct BoxQuery::Impl {
  RTCScene scene = nullptr;
  std::vector<Box> storage;    // the boxes in world space (the exact test)
  Occupancy occupancy;         // the flat forms' (the two-level form has none)
  RTCGeometry flat = nullptr;  // refittable flat geometry
  // Two levels: the groups' scenes and instances, and group g's box ids.
  std::vector<RTCScene> groups;
  std::vector<RTCGeometry> instances;
  std::vector<std::vector<uint32_t>> ids;
  std::vector<std::vector<Box>> local;
  /// The box id of a query hit.
  uint32_t id(const RTCPointQueryFunctionArguments* args) const {
    if (ids.empty()) return args->primID;
    return ids[args->context->instID[0]][args->primID];
  }
};

namespace {
struct QueryState {
  const BoxQuery::Impl* impl;
  std::vector<uint32_t>* out;
  Vec3 p;
};

struct RegionQueryState {
  const BoxQuery::Impl* impl;
  std::vector<uint32_t>* out;
  Box region;
};

void boxBounds(const RTCBoundsFunctionArguments* args) {
  const auto* boxes = static_cast<const std::vector<Box>*>(args->geometryUserPtr);
  const Box& b = (*boxes)[args->primID];
  args->bounds_o->lower_x = b.lo.x;
  args->bounds_o->lower_y = b.lo.y;
  args->bounds_o->lower_z = b.lo.z;
  args->bounds_o->upper_x = b.hi.x;
  args->bounds_o->upper_y = b.hi.y;
  args->bounds_o->upper_z = b.hi.z;
}

bool boxPointQuery(RTCPointQueryFunctionArguments* args) {
  auto* st = static_cast<QueryState*>(args->userPtr);
  // Embree reports candidates whose bounds may touch the query: re-test exactly, in world space.
  const uint32_t e = st->impl->id(args);
  if (st->impl->storage[e].contains(st->p)) st->out->push_back(e);
  return false;
}
bool boxRegionQuery(RTCPointQueryFunctionArguments* args) {
  auto* st = static_cast<RegionQueryState*>(args->userPtr);
  // The query sphere encloses the region; keep exactly the boxes that overlap the region.
  const uint32_t e = st->impl->id(args);
  if (st->impl->storage[e].overlaps(st->region)) st->out->push_back(e);
  return false;
}

/// A user geometry over `boxes` (bounds from boxBounds), committed.
RTCGeometry boxGeometry(RTCDevice device, std::vector<Box>& boxes, RTCBuildQuality quality) {
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
  rtcSetGeometryUserPrimitiveCount(geom, unsigned(boxes.size()));
  rtcSetGeometryUserData(geom, &boxes);
  rtcSetGeometryBoundsFunction(geom, boxBounds, &boxes);
  rtcSetGeometryBuildQuality(geom, quality);
  // No geometry callback: each query passes its own (Embree would call both).
  rtcCommitGeometry(geom);
  return geom;
}
}  // namespace

BoxQuery::BoxQuery(const std::vector<Box>& boxes, bool refittable) : impl_(std::make_unique<Impl>()) {
  auto t0 = std::chrono::steady_clock::now();
  impl_->storage = boxes;
  RTCDevice device = sharedDevice();
  impl_->scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_MEDIUM);
  if (refittable) rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_DYNAMIC);
  if (!boxes.empty()) {
    RTCGeometry geom =
        boxGeometry(device, impl_->storage, refittable ? RTC_BUILD_QUALITY_REFIT : RTC_BUILD_QUALITY_MEDIUM);
    rtcAttachGeometry(impl_->scene, geom);
    if (refittable)
      impl_->flat = geom;
    else
      rtcReleaseGeometry(geom);
  }
  rtcCommitScene(impl_->scene);
  impl_->occupancy.build(impl_->storage);
  buildMs_ = msSince(t0);
}

BoxQuery::BoxQuery(const std::vector<Box>& boxes, const std::vector<std::vector<uint32_t>>& ids,
                   const std::vector<std::vector<Box>>& local, const std::vector<Affine>& toWorld)
    : impl_(std::make_unique<Impl>()) {
  auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  m.storage = boxes;
  m.ids = ids;
  m.local = local;
  RTCDevice device = sharedDevice();
  m.scene = rtcNewScene(device);
  rtcSetSceneFlags(m.scene, RTC_SCENE_FLAG_DYNAMIC);
  rtcSetSceneBuildQuality(m.scene, RTC_BUILD_QUALITY_LOW);
  for (size_t g = 0; g < ids.size(); ++g) {
    RTCScene group = rtcNewScene(device);
    rtcSetSceneBuildQuality(group, RTC_BUILD_QUALITY_MEDIUM);
    if (!m.local[g].empty()) {
      RTCGeometry geom = boxGeometry(device, m.local[g], RTC_BUILD_QUALITY_MEDIUM);
      rtcAttachGeometry(group, geom);
      rtcReleaseGeometry(geom);
    }
    rtcCommitScene(group);
    RTCGeometry inst = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, group);
    setTransform(inst, toWorld[g]);
    rtcAttachGeometryByID(m.scene, inst, unsigned(g));
    m.groups.push_back(group);
    m.instances.push_back(inst);
  }
  rtcCommitScene(m.scene);
  buildMs_ = msSince(t0);
}

void BoxQuery::refit(const std::vector<Box>& boxes) {
  if (!impl_->flat || boxes.size() != impl_->storage.size())
    throw std::logic_error("BoxQuery::refit: not a refittable query over as many boxes");
  impl_->storage = boxes;
  rtcCommitGeometry(impl_->flat);
  rtcCommitScene(impl_->scene);
  impl_->occupancy.build(impl_->storage);
}

void BoxQuery::move(const std::vector<Box>& boxes, const std::vector<Affine>& toWorld) {
  if (impl_->ids.empty() && !impl_->storage.empty()) throw std::logic_error("BoxQuery::move: not a two-level query");
  impl_->storage = boxes;
  for (size_t g = 0; g < impl_->instances.size(); ++g) setTransform(impl_->instances[g], toWorld[g]);
  rtcCommitScene(impl_->scene);
}

BoxQuery::~BoxQuery() {
  if (!impl_) return;
  if (impl_->flat) rtcReleaseGeometry(impl_->flat);
  for (RTCGeometry g : impl_->instances) rtcReleaseGeometry(g);
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  for (RTCScene g : impl_->groups) rtcReleaseScene(g);
}

void BoxQuery::query(Vec3 p, std::vector<uint32_t>& out) const {
  if (impl_->storage.empty() || !impl_->occupancy.holds(p)) return;
  RTCPointQuery q;
  q.x = p.x;
  q.y = p.y;
  q.z = p.z;
  q.radius = 0.0f;
  q.time = 0.0f;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  QueryState st{impl_.get(), &out, p};
  rtcPointQuery(impl_->scene, &q, &ctx, boxPointQuery, &st);
}

size_t BoxQuery::occupancyCells() const { return impl_->occupancy.cells(); }

void BoxQuery::queryRegion(const Box& region, std::vector<uint32_t>& out) const {
  if (impl_->storage.empty() || region.empty()) return;
  const Vec3 c = region.center();
  RTCPointQuery q;
  q.x = c.x;
  q.y = c.y;
  q.z = c.z;
  // Larger than the half-diagonal by a relative and an absolute (coordinate-scale) margin, so
  // that rounding of the centre and in Embree's culling never drops a box touching a corner;
  // the callback's exact test removes the extra boxes.
  const float scale = std::max({std::fabs(c.x), std::fabs(c.y), std::fabs(c.z), 1e-3f});
  q.radius = length(region.diagonal()) * 0.5f * 1.001f + 1e-5f * scale;
  q.time = 0.0f;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  RegionQueryState st{impl_.get(), &out, region};
  rtcPointQuery(impl_->scene, &q, &ctx, boxRegionQuery, &st);
}

}  // namespace restir
