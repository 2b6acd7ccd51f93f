#include "lights/bvh_source.h"

#include <tbb/blocked_range.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "core/error.h"
#include "core/sampling.h"
#include "render/parallel.h"
#include "simd/kernels.h"

namespace restir {

void BvhSource::fillBounds(CubeList& c) const {
  const size_t n = c.overlapping.size();
  c.stride = (n + 15) / 16 * 16;
  c.bounds.assign(6 * c.stride, 0.0f);
  for (size_t i = 0; i < n; ++i) {
    const Box& b = boxes_[c.overlapping[i]];
    for (int a = 0; a < 3; ++a) c.bounds[a * c.stride + i] = b.lo[a], c.bounds[(3 + a) * c.stride + i] = b.hi[a];
  }
}

const BvhSource::CubeList* BvhSource::cubeList(const std::array<int32_t, 3>& cube, CubeList& own,
                                               Scratch& scratch) const {
  if (const auto it = cubes_->lists.find(cube); it != cubes_->lists.end()) return it->second.get();
  // A region query over the cube into the cell's own list (its corners rounded to the nearest
  // floats: the float box still holds every point whose cube this is, the rounding being
  // monotonic).
  const double h = cell_;
  own.region = Box{Vec3(float(cube[0] * h), float(cube[1] * h), float(cube[2] * h)),
                   Vec3(float((cube[0] + 1) * h), float((cube[1] + 1) * h), float((cube[2] + 1) * h))};
  own.overlapping.clear();
  query_->queryRegion(own.region, own.overlapping);
  std::sort(own.overlapping.begin(), own.overlapping.end());
  fillBounds(own);
  ++scratch.misses, ++scratch.probeQueries;
  // Kept for every thread, unless the cache is full or this thread's cubes were too many to
  // share at its last probe (then the list serves the cell's points until its next cube).
  const size_t bytes = own.bytes();
  if (scratch.listAlone || cubes_->bytes.load(std::memory_order_relaxed) + bytes > cacheBytes_) return nullptr;
  // Another thread may have listed the same cube meanwhile: then its list (the same) serves.
  const auto [it, inserted] = cubes_->lists.emplace(cube, std::make_unique<const CubeList>(std::move(own)));
  if (inserted) cubes_->bytes.fetch_add(bytes, std::memory_order_relaxed);
  return it->second.get();
}

uint32_t BvhSource::containing(const CubeList& c, Vec3 x, uint32_t* out) const {
  const uint32_t n = uint32_t(c.overlapping.size());
  // Box::contains for many boxes at a time (simd::boxesContaining), the ids that pass in order.
  uint32_t count = 0;
  if (simd::boxesContaining(c.bounds.data(), c.stride, c.overlapping.data(), n, &x.x, out, &count)) return count;
  for (uint32_t e : c.overlapping)
    if (boxes_[e].contains(x)) out[count++] = e;
  return count;
}

std::vector<Box> influenceBoxes(const EmitterSet& set, const InfluenceOptions& opt, const RayTracer& tracer) {
  const size_t n = set.size();
  std::vector<Box> boxes(n);
  if (n == 0) return boxes;
  double meanL = 0;
  for (const Emitter& e : set.emitters) meanL += luminance(e.Le);
  meanL /= double(n);
  parallelFor(tbb::blocked_range<size_t>(0, n, 1024), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t i = range.begin(); i < range.end(); ++i) {
      const Emitter& e = set.emitters[i];
      Box tri;
      tri.extend(e.p0);
      tri.extend(e.p0 + e.e1);
      tri.extend(e.p0 + e.e2);
      float r = float(std::sqrt(double(luminance(e.Le)) * e.area() / (opt.threshold * meanL)));
      Box b{tri.lo - Vec3(r), tri.hi + Vec3(r)};
      // One-sided emitters light only their front half-space: cut the box at the emitter's
      // plane when the plane is axis-aligned (exact; other orientations keep the full box).
      if (opt.clip && !e.twoSided())
        for (int a = 0; a < 3; ++a) {
          if (e.n[a] > 0.999f) b.lo[a] = tri.lo[a];
          if (e.n[a] < -0.999f) b.hi[a] = tri.hi[a];
        }
      if (opt.visibility) {
        // Visibility-aware box (the poster's Fig. 4b): each side moves in to the farthest point
        // that one of visRays cosine-distributed rays from the emitter reaches.
        Box reach = tri;
        Frame frame(e.n);
        Vec3 c = e.centroid();
        for (int k = 0; k < opt.visRays; ++k) {
          Sampler rng(0x7669735f626f78ull, 0, i, uint32_t(k));
          float u1 = rng.next(), u2 = rng.next();
          Vec3 d = frame.toWorld(sampleCosineHemisphere(u1, u2));
          if (e.twoSided() && rng.next() < 0.5f) d = -d;
          // Distance to the simple box's boundary along d.
          float tMax = kInf;
          for (int a = 0; a < 3; ++a) {
            if (d[a] > 0) tMax = std::min(tMax, (b.hi[a] - c[a]) / d[a]);
            if (d[a] < 0) tMax = std::min(tMax, (b.lo[a] - c[a]) / d[a]);
          }
          Vec3 o = c + (dot(d, e.n) >= 0 ? e.n : -e.n) * tracer.epsilon();
          Hit h = tracer.intersect(o, d, 0.0f, tMax);
          reach.extend(o + d * std::min(h.t, tMax));
        }
        b = Box{vmax(b.lo, reach.lo), vmin(b.hi, reach.hi)};
      }
      boxes[i] = b;
    }
  });
  return boxes;
}

BvhSource::BvhSource(const EmitterSet& set, const RayTracer& tracer, const InfluenceOptions& opt, Mode mode,
                     double defensiveFraction, bool cache, bool small)
    : set_(set),
      tracer_(tracer),
      opt_(opt),
      n_(uint32_t(set.size())),
      mode_(mode),
      fraction_(defensiveFraction),
      allowSmall_(small),
      uniform_(set, EmitterSelector::Kind::Uniform) {
  auto t0 = std::chrono::steady_clock::now();
  boxes_ = influenceBoxes(set, opt, tracer);
  makeSpheres();
  auto t1 = std::chrono::steady_clock::now();
  query_ = std::make_unique<BoxQuery>(boxes_);
  if (mode == Mode::Adaptive) shareTree_ = std::make_unique<LightTree>(set), shares_ = std::make_unique<ShareMap>();
  // Cache cubes a quarter of the median box's smallest side: small enough that a cube
  // overlaps few more boxes than a point inside it, large enough for many pixels to share it.
  // The adaptive share's cubes are the same size, with the cache or without.
  if (!boxes_.empty()) {
    std::vector<float> sides;
    sides.reserve(boxes_.size());
    for (const Box& b : boxes_) {
      if (b.empty()) continue;
      Vec3 d = b.diagonal();
      sides.push_back(std::min(d.x, std::min(d.y, d.z)));
    }
    if (!sides.empty()) {
      std::nth_element(sides.begin(), sides.begin() + sides.size() / 2, sides.end());
      cell_ = 0.25f * sides[sides.size() / 2];
      if (!(cell_ > 0) || !std::isfinite(cell_)) cell_ = 0;
    }
    shareCells_ = GridCells(cell_ > 0 ? cell_ : 1.0f);
    if (!cache) cell_ = 0;
  }
  if (cell_ > 0) cubes_ = std::make_unique<CubeCache>(), invCell_ = 1.0 / double(cell_);
  boxesMs_ = std::chrono::duration<double, std::milli>(t1 - t0).count();
  buildMs_ = boxesMs_ + query_->buildMs() + (shareTree_ ? shareTree_->buildMs() : 0.0);
  chooseSmallSet();
}

void BvhSource::chooseSmallSet() {
  small_ = allowSmall_ && n_ > 0 && n_ <= kSmallSet && weighting_ == Weighting::Uniform &&
           (fallback_ == Fallback::Uniform || fallback_ == Fallback::Power);
  all_ = CubeList{};
  smallFallback_.clear();
  if (!small_) return;
  smallFallback_.assign(n_, 0.0f);
  Local none;  // the uniform and power fallbacks' pmfs do not depend on the point
  for (uint32_t e = 0; e < n_; ++e) smallFallback_[e] = fallbackPmf(none, e), all_.overlapping.push_back(e);
  fillBounds(all_);
}

double BvhSource::adaptiveShare(Vec3 x, Scratch& scratch) const {
  const double h = shareCells_.side;
  const int32_t i = shareCells_(x.x), j = shareCells_(x.y), k = shareCells_(x.z);
  Scratch::Share& cached = scratch.shares[gridHash(i, j, k, 1) & (Scratch::kShareCells - 1)];
  if (cached.s >= 0 && cached.i == i && cached.j == j && cached.k == k) return cached.s;
  const std::array<int32_t, 3> cube{i, j, k};
  if (const auto it = shares_->find(cube); it != shares_->end()) {
    cached = {i, j, k, it->second};
    return cached.s;
  }
  // B_in over the boxes holding the cube's centre, B_all over a cut of the tree, both for the
  // ball around the centre that holds the cube, every normal.
  const Vec3 c(float((i + 0.5) * h), float((j + 0.5) * h), float((k + 0.5) * h));
  const TreeQuery q{c, Vec3(0, 0, 1), float(0.8661 * h), -1.0f};
  scratch.centre.clear();
  sortedQuery(c, scratch.centre);  // the sum's order
  const auto& nodes = shareTree_->nodes();
  double in = 0, all = 0;
  for (uint32_t e : scratch.centre) in += lightTreeImportance(nodes[shareTree_->leafOf(e)], q);
  // B_in = 0 (no box holds the centre, as for most cubes where the boxes are small) makes the
  // share 1 whatever B_all is: no cut then.
  if (in > 0) {
    shareTree_->buildCut(q, 32, scratch.cut, scratch.heap);
    for (const LightCut::Entry& en : scratch.cut.entries) all += en.importance;
  }
  const double share = all > 0 ? 1.0 - std::min(in / all, 1.0) : 1.0;
  cached = {i, j, k, std::max(share, 1.0 / 64.0)};
  shares_->emplace(cube, cached.s);  // another thread may have put the same value first
  return cached.s;
}

void BvhSource::setWeighting(Weighting w) {
  weighting_ = w;
  if (w == Weighting::Bound && !shareTree_) {
    shareTree_ = std::make_unique<LightTree>(set_);
    buildMs_ += shareTree_->buildMs();
  }
  chooseSmallSet();
}

void BvhSource::setFallback(Fallback fallback, FallbackSource source) {
  fallback_ = fallback;
  fallbackFull_ = true;
  if (fallback == Fallback::Power) {
    power_ = std::make_unique<EmitterSelector>(set_, EmitterSelector::Kind::Power);
    for (uint32_t e = 0; e < n_; ++e) fallbackFull_ &= power_->pmf(e) > 0;
  }
  if (fallback == Fallback::Grid) {
    if (!source.grid) throw std::logic_error("BvhSource: the grid fallback needs a grid");
    grid_ = std::move(source.grid);
    fallbackFull_ = true;  // zero only where an emitter cannot light the point (grid_source.h)
  }
  if (fallback == Fallback::Tiles) {
    if (!source.tiles) throw std::logic_error("BvhSource: the tiles fallback needs tiles");
    tiles_ = std::move(source.tiles);
    fallbackFull_ = tiles_->fullSupport();
  }
  if (fallback == Fallback::Tree) {
    if (!source.tree) throw std::logic_error("BvhSource: the tree fallback needs a light tree");
    tree_ = std::move(source.tree);
    fallbackFull_ = tree_->fullSupport();
  }
  chooseSmallSet();
}

std::vector<Affine> BvhSource::groupPoses() const {
  std::vector<Affine> poses = set_.animationPose;
  poses.push_back(Affine());  // the static emitters
  return poses;
}

std::unique_ptr<BoxQuery> BvhSource::twoLevelQuery() const {
  const size_t statics = set_.animationPose.size();
  std::vector<std::vector<uint32_t>> ids(statics + 1);
  std::vector<std::vector<Box>> local(statics + 1);
  double meanL = 0;
  for (const Emitter& e : set_.emitters) meanL += luminance(e.Le);
  meanL /= double(std::max<size_t>(1, set_.size()));
  for (uint32_t e = 0; e < n_; ++e) {
    const int32_t k = set_.animationOf[e];
    const size_t g = k < 0 ? statics : size_t(k);
    ids[g].push_back(e);
    if (k < 0) {
      local[g].push_back(boxes_[e]);  // static: the world box itself
      continue;
    }
    // The world box (the triangle's box grown by r, perhaps clipped) lies in the ball about the
    // moved centroid of radius sqrt(3) (hi rho + r_max), rho the local triangle's radius about
    // its centroid and r_max = hi r_local the largest radius its area reaches; mapped back, in
    // the ball of that radius / lo about the local centroid, lo <= hi the pose's stretch bounds.
    const Emitter& l = set_.local[e];
    const Vec3 c = l.centroid();
    const float rho = l.boundingRadius();
    const double rLocal = std::sqrt(double(luminance(l.Le)) * l.area() / (opt_.threshold * meanL));
    const double lo = set_.stretchLo[g], hi = set_.stretchHi[g];
    const float R = float(std::sqrt(3.0) * (hi * rho + hi * rLocal) / lo * 1.001) + 1e-6f * (length(c) + 1.0f);
    local[g].push_back(Box{c - Vec3(R), c + Vec3(R)});
  }
  return std::make_unique<BoxQuery>(boxes_, ids, local, groupPoses());
}

void BvhSource::setUpdate(Update update) {
  update_ = update;
  if (set_.animationOf.empty()) return;  // a static scene never updates
  auto t0 = std::chrono::steady_clock::now();
  if (update == Update::Refit) query_ = std::make_unique<BoxQuery>(boxes_, /*refittable=*/true);
  if (update == Update::TwoLevel) query_ = twoLevelQuery();
  if (update == Update::Rebuild) query_ = std::make_unique<BoxQuery>(boxes_);
  buildMs_ = boxesMs_ + std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void BvhSource::makeSpheres() {
  spheres_.resize(set_.size());
  for (size_t i = 0; i < set_.size(); ++i) {
    const Emitter& e = set_.emitters[i];
    const float r = e.boundingRadius();
    spheres_[i] = {e.centroid(), r * r};
  }
}

void BvhSource::update() {
  auto t0 = std::chrono::steady_clock::now();
  boxes_ = influenceBoxes(set_, opt_, tracer_);
  makeSpheres();
  auto t1 = std::chrono::steady_clock::now();
  switch (update_) {
    case Update::Rebuild:
      query_ = std::make_unique<BoxQuery>(boxes_);
      break;
    case Update::Refit:
      query_->refit(boxes_);
      break;
    case Update::TwoLevel:
      query_->move(boxes_, groupPoses());
      break;
  }
  if (power_) power_ = std::make_unique<EmitterSelector>(set_, EmitterSelector::Kind::Power);
  if (shareTree_) shareTree_->refit(set_);
  if (shares_) shares_->clear();
  if (cubes_) cubes_->lists.clear(), cubes_->bytes = 0;  // the scratches, which point into it, go too
  if (tiles_) tiles_->update(), fallbackFull_ = tiles_->fullSupport();
  if (tree_) tree_->update();
  if (grid_) {
    if (!remakeGrid) throw std::logic_error("BvhSource::update: the grid fallback cannot be remade");
    grid_ = remakeGrid();
  }
  chooseSmallSet();  // the boxes and the power fallback's pmfs anew
  boxesMs_ = std::chrono::duration<double, std::milli>(t1 - t0).count();
  buildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

nlohmann::json BvhSource::stats(std::span<const Scratch* const> scratches) const {
  uint64_t points = 0, sum = 0, mx = 0, empty = 0, misses = 0, bypassed = 0;
  double shares = 0;
  std::vector<const GridSource::Scratch*> grids;
  for (const Scratch* s : scratches) {
    points += s->points, sum += s->relevantSum, empty += s->empty, misses += s->misses, bypassed += s->bypassed;
    shares += s->shareSum;
    mx = std::max(mx, s->relevantMax);
    if (s->grid) grids.push_back(s->grid.get());
  }
  nlohmann::json j = {{"bvh_build_ms", buildMs_},
                      {"bvh_boxes_ms", boxesMs_},
                      {"relevant_mean", points ? double(sum) / double(points) : 0.0},
                      {"relevant_max", mx},
                      {"relevant_empty_fraction", points ? double(empty) / double(points) : 0.0},
                      {"fallback_share_mean", points > empty ? shares / double(points - empty) : 0.0},
                      {"region_queries_per_point", points ? double(misses) / double(points) : 0.0},
                      {"direct_queries_per_point", points ? double(bypassed) / double(points) : 0.0},
                      {"region_cache_cubes", cubes_ ? cubes_->lists.size() : 0},
                      {"region_cache_mb", cubes_ ? double(cubes_->bytes.load()) / double(1 << 20) : 0.0}};
  if (grid_) j.update(grid_->stats(std::span<const GridSource::Scratch* const>(grids)));
  if (tree_) j.update(tree_->stats({}));  // tree_build_ms and the tree's size
  return j;
}

BvhSource makeBvhSource(const EmitterSet& set, const RayTracer& tracer, Params& params) {
  InfluenceOptions io;
  io.threshold = params.getFloat("bvh.threshold", io.threshold, 1e-12, 1e6);
  io.clip = params.getBool("bvh.clip", io.clip);
  io.visibility = params.getString("bvh.boxes", "simple", {"simple", "visibility"}) == "visibility";
  io.visRays = int(params.getInt("bvh.vis_rays", io.visRays, 1, 1 << 16));
  const std::string modeName = params.getString("bvh.mode", "truncated", {"truncated", "defensive", "adaptive"});
  const auto mode = modeName == "truncated"   ? BvhSource::Mode::Truncated
                    : modeName == "defensive" ? BvhSource::Mode::Defensive
                                              : BvhSource::Mode::Adaptive;
  const double fraction = params.getFloat("bvh.defensive_fraction", 0.125, 0.0, 1.0);
  const bool cache = params.getBool("bvh.cache", true);
  const bool small = params.getBool("bvh.small", true);
  const std::string fallback =
      params.getString("bvh.fallback", "uniform", {"uniform", "power", "grid", "tiles", "tree"});
  const bool moving = !set.animationOf.empty();
  if (moving && io.visibility)
    throw InputError(
        "bvh.boxes=visibility needs rays from every emitter each frame in an animated scene; use "
        "bvh.boxes=simple");
  const std::string weighting = params.getString("bvh.weighting", "uniform", {"uniform", "bound"});
  const uint32_t cacheMb = uint32_t(params.getInt("bvh.cache_mb", BvhSource::kCacheMb, 0, 1 << 20));
  BvhSource source(set, tracer, io, mode, fraction, cache, small);
  source.setCacheBytes(size_t(cacheMb) << 20);
  if (weighting == "bound") source.setWeighting(BvhSource::Weighting::Bound);
  source.setStratify(params.getBool("candidates.stratify", false));
  if (fallback == "power") source.setFallback(BvhSource::Fallback::Power);
  // Each fallback source built on its own (designated initializers that leave members out
  // draw -Wmissing-field-initializers from GCC 12).
  BvhSource::FallbackSource behind;
  if (fallback == "grid") {
    behind.grid = std::make_unique<GridSource>(makeGridSource(set, tracer, params));
    source.setFallback(BvhSource::Fallback::Grid, std::move(behind));
    if (moving)
      source.remakeGrid = [&set, &tracer, keys = params]() mutable {
        return std::make_unique<GridSource>(makeGridSource(set, tracer, keys));
      };
  }
  if (fallback == "tiles") {
    behind.tiles = std::make_unique<TileSource>(makeTileSource(set, tracer, params));
    source.setFallback(BvhSource::Fallback::Tiles, std::move(behind));
  }
  if (fallback == "tree") {
    behind.tree = std::make_unique<TreeSource>(makeTreeSource(set, tracer, params));
    source.setFallback(BvhSource::Fallback::Tree, std::move(behind));
  }
  if (moving || params.has("bvh.update")) {
    const std::string u = params.getString("bvh.update", "two-level", {"rebuild", "refit", "two-level"});
    source.setUpdate(u == "rebuild" ? BvhSource::Update::Rebuild
                     : u == "refit" ? BvhSource::Update::Refit
                                    : BvhSource::Update::TwoLevel);
  }
  return source;
}

}  // namespace restir
