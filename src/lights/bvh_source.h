// `candidates.source=bvh`, the poster's candidate source (Gardishyan et al.): a BVH over the
// emitters' influence boxes, candidates uniform among the emitters whose box contains the
// shading point. Keys (makeBvhSource): bvh.threshold, bvh.mode, bvh.defensive_fraction,
// bvh.boxes, bvh.vis_rays, bvh.clip, bvh.cache, bvh.small (docs/usage.md).
#pragma once
#include <tbb/concurrent_unordered_map.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "accel/ray_tracer.h"
#include "core/params.h"
#include "lights/candidate_source.h"
#include "lights/emitters.h"
#include "lights/grid_source.h"
#include "lights/light_tree.h"
#include "lights/tile_source.h"
#include "lights/tree_source.h"
#include "simd/kernels.h"

namespace restir {

/// Influence boxes of the emitters (the poster's volumes of influence). For emitter e of luminance L_e and
/// area A_e, the radius is r_e = sqrt(L_e A_e / (threshold * Lbar)), Lbar the mean emitter
/// luminance: the distance where the irradiance bound L_e A_e / d^2 falls to threshold * Lbar.
/// Boxes scale with the scene, and do not change when all emission is scaled.
struct InfluenceOptions {
  double threshold = 1e-2;  // `bvh.threshold` (default from the sweep in docs/results.md)
  bool clip = true;         // `bvh.clip`: cut one-sided emitters' boxes at their plane (axis-aligned normals)
  bool visibility = false;  // `bvh.boxes=visibility`: shrink each box side to the farthest ray hit
  int visRays = 64;         // `bvh.vis_rays`
};
std::vector<Box> influenceBoxes(const EmitterSet& set, const InfluenceOptions& opt, const RayTracer& tracer);

/// The poster's method: a BVH over influence boxes; candidates uniform among the emitters
/// whose box contains x (R(x)), uniform over all emitters when R(x) is empty.
/// Defensive mode draws n_uni = round(fraction * M) candidates uniformly over all emitters and
/// evaluates the mixture pmf (n_bvh p_bvh + n_uni p_uni) / M for every candidate.
/// Adaptive mode (`bvh.mode=adaptive`) is defensive with a share s(x) that follows how much of
/// the emitters' light R(x) holds, measured with a light tree's importance (light_tree.h) for
/// the ball around the centre c of x's cube of a fixed grid, every normal: B_in = the sum of
/// the leaf importances of the emitters whose boxes hold c, B_all = the sum over a 32-node cut
/// of the tree (each node's importance bounds its emitters'), s = 1 - B_in / B_all, at least
/// 1/64; n_uni = round(s M), at least 1. Any s in (0, 1] keeps the pmf exact and the support
/// full; s is a function of the cube alone, so of x alone.
class BvhSource {
 public:
  enum class Mode { Truncated, Defensive, Adaptive };
  /// What candidates come from outside R(x) (`bvh.fallback`): the defensive share, and all of
  /// them where R(x) is empty.
  enum class Fallback { Uniform, Power, Grid, Tiles, Tree };
  /// How candidates inside R(x) are drawn (`bvh.weighting`): uniformly (the poster), or in
  /// proportion to each emitter's irradiance bound at x (boundWeight).
  enum class Weighting { Uniform, Bound };
  /// Small sets (`bvh.small`): with at most kSmallSet emitters, uniform weighting and the
  /// uniform or power fallback, R(x) comes from testing every box (no region query, no cube
  /// lists), p_R from a table of every emitter made at prepare(), and a block's pmfs from a
  /// table of pmf(l, e, M) over all emitters (smallTable), instead of a box test, a search and
  /// a mixture per candidate. R(x) and every pmf are the same, bit for bit (the same tests,
  /// the same expressions).
  static constexpr uint32_t kSmallSet = 64;
  /// Small sets, per thread: R(x) of the last point prepared, and what it determines, made again
  /// only where R(x) (its bits), or for the table n_uni and M, differ from the last ones: p_R by
  /// emitter, R(x)'s ListIndex, and the table of pmf(l, e, M) by emitter. Arrays padded for
  /// simd::shortList and initialised throughout (zeros past the emitters). Like the cube
  /// cache's cells, it is made anew after update() (a new scratch).
  struct SmallScratch {
    std::array<uint32_t, kSmallSet + simd::kShortList> list{};
    std::array<float, kSmallSet + simd::kShortList> pR{}, table{};
    ListIndex index;
    uint64_t mask = 0;
    uint32_t tableUni = 0, tableM = 0;
    bool filled = false, tableFilled = false;
  };
  struct Local {
    const uint32_t* relevant = nullptr;
    uint32_t count = 0;
    ListIndex index;  // uniform draws from R(x) and their exact pmfs (count > 0)
    Vec3 x;
    GridSource::Local grid;  // with the grid fallback
    TileSource::Local tile;  // with the tiles fallback
    TreeSource::Local tree;  // with the tree fallback
    double share = 0;        // defensive and adaptive: the fallback's share of the candidates
    // Bound weighting: x's normal, the running sums of R(x)'s weights and their total (cdf null
    // where every weight is zero: then uniform in R(x)).
    Vec3 n;
    const float* cdf = nullptr;
    float total = 0;
    // Small sets: p_R(e) of every emitter (zero outside R(x)), and the scratch's state behind
    // it (the pmf table, which sampleBlock makes when it needs it).
    const float* pR = nullptr;
    SmallScratch* small = nullptr;
  };
  /// Cubes in the per-thread cache of prepare() (direct-mapped by grid coordinates).
  static constexpr uint32_t kCacheCells = 128;
  /// The region cache turns itself off where it does not pay: where the cubes are far smaller
  /// than a pixel's footprint, most points fall in a cube other than their thread's recent ones
  /// and look it up in the shared lists, or list it, which costs more than a direct point query
  /// (`fairground`'s tiny boxes at 1M emitters); a lookup costs more too where R(x) is mostly
  /// empty. So where, of a probe of kProbePoints points, more than one in kMaxListShare listed
  /// a cube (a list for a point or two: there, too, later lists stay with the thread), or more
  /// than one in kMaxMissShare missed the thread's cells and R(x) held fewer than one emitter
  /// on average, the next kBypassPoints query directly. Where R(x) is large (`mess`, `city`)
  /// the shared lists pay even where the threads' cells miss, and a frame that lists many
  /// cubes is paid back by the frames after it. R(x) is the same either way, so the image does
  /// not depend on it.
  static constexpr uint32_t kProbePoints = 256, kBypassPoints = 4096, kMaxMissShare = 8, kMaxListShare = 2;
  /// The boxes that overlap one cube of the cache's grid, in increasing emitter order, with
  /// their bounds as rows lo.x, lo.y, lo.z, hi.x, hi.y, hi.z of `stride` floats (structure of
  /// arrays, for the SIMD filter). Any region containing x serves x exactly.
  struct CubeList {
    Box region;
    std::vector<uint32_t> overlapping;
    std::vector<float> bounds;
    size_t stride = 0;
    size_t bytes() const { return sizeof(CubeList) + overlapping.size() * 4 + bounds.size() * 4; }
  };
  /// The cubes' lists that the threads share and keep from frame to frame until the emitters
  /// move (a list depends on the cube and the boxes alone), up to `bvh.cache_mb` (setCacheBytes;
  /// kCacheMb by default); a cube past that is queried into the thread's own cell.
  static constexpr uint32_t kCacheMb = 256;
  /// Per-thread state of prepare(): the relevant list, and a direct-mapped cache of pointers to
  /// the shared cube lists. Shading points of nearby pixels mostly fall in cubes already
  /// listed, so one Embree query serves many of them, this frame and the next; the result is
  /// exact either way.
  struct Scratch {
    struct Cell {
      std::array<int32_t, 3> cube{};
      bool filled = false;
      const CubeList* shared = nullptr;  // the cube's shared list, or null: the list is `own`
      CubeList own;                      // where the shared cache is full or the thread lists alone
      const CubeList& list() const { return shared ? *shared : own; }
    };
    std::vector<uint32_t> relevant;
    // R(x) from a cube's list: room for the longest list seen, grown only (never cleared, so
    // that a point's list costs no fill of the room first).
    std::vector<uint32_t> listed;
    std::vector<float> cdf;  // bound weighting
    SmallScratch small;      // small sets (smallSet())
    std::vector<Cell> cells = std::vector<Cell>(kCacheCells);
    // Adaptive mode: the share s of recently seen grid cubes (direct-mapped by coordinates).
    struct Share {
      int32_t i = 0, j = 0, k = 0;
      double s = -1;  // -1: empty
    };
    static constexpr uint32_t kShareCells = 4096;
    std::vector<Share> shares = std::vector<Share>(kShareCells);
    std::vector<uint32_t> centre;  // R(c) of a cube's centre
    LightCut cut;                  // the cut of B_all
    LightCut::Heap heap;
    uint64_t misses = 0;  // region queries run (cubes no thread had listed)
    // The cache's probe: of its last `probed` points (at most kProbePoints), `probeMisses`
    // missed the thread's cells, `probeQueries` listed a cube, and their R(x) held
    // `probeRelevant` emitters in all; where that says the cache does not pay, the next
    // kBypassPoints points query directly (`bypassLeft`).
    uint32_t probed = 0, probeMisses = 0, probeQueries = 0, bypassLeft = 0;
    bool listAlone = false;  // the last probe listed too many cubes: list them in the cells only
    uint64_t probeRelevant = 0;
    uint64_t bypassed = 0;  // points that queried directly with the cache on
    // recordPoint's statistics of |R(x)| over the candidate stage's shading points.
    uint64_t points = 0, relevantSum = 0, relevantMax = 0, empty = 0;
    double shareSum = 0;                        // the fallback share s over the points where R(x) is not empty
    std::unique_ptr<GridSource::Scratch> grid;  // with the grid fallback
    std::unique_ptr<TreeSource::Scratch> tree;  // with the tree fallback
  };
  /// `cache`: use the per-thread region cache (`bvh.cache`); `small`: the small-set path where
  /// it applies (`bvh.small`). The result depends on neither.
  BvhSource(const EmitterSet& set, const RayTracer& tracer, const InfluenceOptions& opt, Mode mode,
            double defensiveFraction, bool cache = true, bool small = true);
  /// The source behind a grid, tiles or tree fallback (the one `setFallback` names).
  struct FallbackSource {
    std::unique_ptr<GridSource> grid;
    std::unique_ptr<TileSource> tiles;
    std::unique_ptr<TreeSource> tree;
  };
  /// Candidates from outside R(x) from `fallback` instead of uniformly: power (an alias table),
  /// or the grid, tiles or tree source of `source`, which must be given.
  void setFallback(Fallback fallback, FallbackSource source = {});
  /// The shared cube lists' budget in bytes (`bvh.cache_mb`).
  void setCacheBytes(size_t bytes) { cacheBytes_ = bytes; }
  /// The tiles fallback: this frame's tiles (tile_source.h).
  void beginFrame(FrameKey frame) {
    if (tiles_) tiles_->beginFrame(frame);
  }
  /// How update() follows moving emitters (`bvh.update`): a new BVH each frame, Embree's refit
  /// of one BVH, or two levels (a BVH per animated mesh over its boxes in the mesh's own space,
  /// built once, one for the static emitters, and a top level over their instances). R(x) is
  /// the same set each way: only the culling differs, the containment test is exact.
  enum class Update { Rebuild, Refit, TwoLevel };
  /// Builds the box query `update` needs (for an animated scene's emitters).
  void setUpdate(Update update);
  /// The emitters moved: every box anew from its own emitter (a radius depends on the emitter's
  /// luminance and area and on the mean luminance, none of which moves), the query by `bvh.update`,
  /// the fallback's tables anew.
  void update();
  /// `bvh.fallback=grid` with moving emitters: makes the grid anew for update().
  std::function<std::unique_ptr<GridSource>()> remakeGrid;
  /// R(x) in increasing emitter order (so that candidates are a function of (seed, frame,
  /// pixel) only, whatever Embree's traversal order or the cache's state).
  Local prepare(const SurfacePoint& sp, Scratch& scratch) const {
    Local l;  // one Local, filled in place (prepare's one return: no copy of it)
    prepareBoxes(sp, scratch, l);
    if (weighting_ == Weighting::Bound && l.count > 0) weigh(l, sp.n, scratch);
    if (mode_ == Mode::Defensive) l.share = fraction_;
    if (mode_ == Mode::Adaptive && sp.valid) l.share = adaptiveShare(sp.x, scratch);
    if (grid_ && sp.valid) {
      if (!scratch.grid) scratch.grid = std::make_unique<GridSource::Scratch>();
      l.grid = grid_->prepare(sp, *scratch.grid);
    }
    if (tiles_ && sp.valid) {
      TileSource::Scratch none;
      l.tile = tiles_->prepare(sp, none);
    }
    if (tree_ && sp.valid) {
      if (!scratch.tree) scratch.tree = std::make_unique<TreeSource::Scratch>();
      l.tree = tree_->prepare(sp, *scratch.tree);
    }
    return l;
  }
  /// The share of x's candidates from the fallback: s(x) (0 truncated), 1 where R(x) is empty.
  float fallbackShare(const Local& l) const { return l.count == 0 ? 1.0f : float(l.share); }
  /// Some emitter of R(x) lies within kappa times its bounding radius (from its centroid) of
  /// x: near enough that points drawn uniformly by area on it give unequal contributions. A
  /// function of x alone (R(x) is). R(x) holds every emitter within its influence radius,
  /// which for all but the dimmest emitters is many times their size.
  bool nearEmitter(const Local& l, const SurfacePoint& x, float kappa) const {
    const float k2 = kappa * kappa;
    for (uint32_t i = 0; i < l.count; ++i) {
      const Sphere& b = spheres_[l.relevant[i]];
      const Vec3 d = x.x - b.centre;
      if (dot(d, d) < k2 * b.radius2) return true;
    }
    return false;
  }
  /// prepare()'s R(x) part, into l (default-made).
  void prepareBoxes(const SurfacePoint& sp, Scratch& scratch, Local& l) const {
    if (smallSet() && sp.valid) return prepareSmall(sp, scratch, l);
    scratch.relevant.clear();
    l.relevant = scratch.relevant.data(), l.x = sp.x;
    if (!sp.valid) return;
    if (cell_ <= 0 || scratch.bypassLeft > 0) {
      // Direct: without the cache, or while the probe says it misses too often.
      if (cell_ > 0) --scratch.bypassLeft, ++scratch.bypassed;
      sortedQuery(sp.x, scratch.relevant);
      l.relevant = scratch.relevant.data(), l.count = uint32_t(scratch.relevant.size());
    } else {
      // The grid cube of x: its list (every box containing a point of the cube overlaps it).
      // Near a cube's face x may land in the neighbour, whose region then holds x within its
      // float bounds or fails the test below: R(x) is exact either way.
      const std::array<int32_t, 3> cube{gridCellNear(sp.x.x, invCell_), gridCellNear(sp.x.y, invCell_),
                                        gridCellNear(sp.x.z, invCell_)};
      auto& c = scratch.cells[gridHash(cube[0], cube[1], cube[2]) & (kCacheCells - 1)];
      // Compared coordinate by coordinate (std::array's != is a call to memcmp).
      if (!c.filled || c.cube[0] != cube[0] || c.cube[1] != cube[1] || c.cube[2] != cube[2]) {
        c.cube = cube, c.filled = true, c.shared = cubeList(cube, c.own, scratch);
        ++scratch.probeMisses;
      }
      if (const CubeList& list = c.list(); list.region.contains(sp.x)) {
        if (scratch.listed.size() < list.overlapping.size()) scratch.listed.resize(list.overlapping.size());
        l.relevant = scratch.listed.data(), l.count = containing(list, sp.x, scratch.listed.data());
      } else {  // not expected (the cube's float bounds hold the points of the cube), but exact
        sortedQuery(sp.x, scratch.relevant);
        l.relevant = scratch.relevant.data(), l.count = uint32_t(scratch.relevant.size());
      }
      scratch.probeRelevant += l.count;
      if (++scratch.probed == kProbePoints) {
        const bool listing = scratch.probeQueries * kMaxListShare > kProbePoints;
        const bool lookingUp = scratch.probeMisses * kMaxMissShare > kProbePoints;
        if (listing || (lookingUp && scratch.probeRelevant < kProbePoints)) scratch.bypassLeft = kBypassPoints;
        scratch.listAlone = listing;
        scratch.probed = scratch.probeMisses = scratch.probeQueries = 0, scratch.probeRelevant = 0;
      }
    }
    if (l.count > 0) l.index = ListIndex(l.count);
  }
  /// Stratified draws (`candidates.stratify`): within each technique's run of candidates (the
  /// fallback's n_uni, then R(x)'s M - n_uni; all M where R(x) is empty), candidate k of the
  /// run's n draws from stratum k of n of its uniform number (stratumOf). Each candidate then
  /// has a pmf of its own, and their mean over the run is the technique's pmf exactly, so
  /// pmf() and the resampling weights (the candidates' mixture) stay the same.
  void setStratify(bool on) { stratify_ = on; }
  bool stratified() const { return stratify_; }
  /// u[0..n) of candidates i0 .. i0 + n - 1 of M, each moved into its stratum.
  void stratify(const Local& l, uint32_t i0, uint32_t M, const float* u, int n, float* out) const {
    const uint32_t nUni = l.count == 0 ? M : uniformCount(l, M);
    // The fallback's run, then R(x)'s, each in one call of the kernel.
    const int fromFallback = int(std::min<uint32_t>(uint32_t(n), nUni > i0 ? nUni - i0 : 0u));
    const double invUni = nUni > 0 ? 1.0 / double(nUni) : 0.0, invRest = nUni < M ? 1.0 / double(M - nUni) : 0.0;
    auto run = [&](int j0, int j1, uint32_t k0, double invN) {
      if (j1 <= j0 || simd::strata(u + j0, k0, invN, j1 - j0, out + j0)) return;
      for (int j = j0; j < j1; ++j) out[j] = stratumOf(u[j], k0 + uint32_t(j - j0), invN);
    };
    run(0, fromFallback, i0, invUni);
    run(fromFallback, n, i0 + uint32_t(fromFallback) - nUni, invRest);
  }
  /// Candidate i of M alone (sampleBlock draws the same).
  uint32_t sample(const Local& l, uint32_t i, uint32_t M, float u, float& pmf) const {
    if (stratify_) stratify(l, i, M, &u, 1, &u);
    return sampleMoved(l, i, M, u, pmf);
  }
  /// sample() from u already in its stratum.
  uint32_t sampleMoved(const Local& l, uint32_t i, uint32_t M, float u, float& pmf) const {
    const bool fromFallback = i < uniformCount(l, M) || l.count == 0;
    const uint32_t e = fromFallback ? sampleFallback(l, u) : sampleRelevant(l, u);
    pmf = this->pmf(l, e, M);
    return e;
  }
  /// sample() for candidates i0, i0 + 1, ... with u[0..n): with R(x) empty and the uniform
  /// fallback all in one block; otherwise the fallback's ones one by one, those from R(x) in one
  /// block.
  void sampleBlock(const Local& l, uint32_t i0, uint32_t M, const float* u, int n, uint32_t* emitter,
                   float* pmf) const {
    float strata[kMaxSampleBlock];
    if (stratify_) {
      stratify(l, i0, M, u, n, strata);
      u = strata;
    }
    if (fallback_ == Fallback::Tiles && l.count == 0 && mode_ == Mode::Truncated) {
      // All from x's tile, with the pmfs the tile holds (pmf() gives the same): the records of
      // all N emitters are not touched.
      tiles_->sampleBlock(l.tile, i0, M, u, n, emitter, pmf);
      return;
    }
    if (l.cdf) {
      for (int j = 0; j < n; ++j) emitter[j] = sampleMoved(l, i0 + uint32_t(j), M, u[j], pmf[j]);
      return;
    }
    // The mixture's weights, once for the block.
    const uint32_t nUni = uniformCount(l, M);
    const float fM = float(M), fUni = float(nUni);
    if (l.small) {
      // Small sets: the emitters as below, their pmfs from the point's table (the fallback's
      // draws first, then R(x)'s).
      const int fromFallback = l.count == 0 ? n : int(std::min<uint32_t>(uint32_t(n), nUni > i0 ? nUni - i0 : 0u));
      const float* table = smallTable(l, M, nUni);
      if (fallback_ == Fallback::Uniform) {  // UniformIndex's draws, then R(x)'s, in one pass
        drawShort(l.relevant, l.count, fromFallback, table, u, n, emitter, pmf);
      } else {
        sampleFallbackBlock(l, u, fromFallback, emitter, pmf);
        for (int k = 0; k < fromFallback; ++k) pmf[k] = table[emitter[k]];
        drawShort(l.relevant, l.count, 0, table, u + fromFallback, n - fromFallback, emitter + fromFallback,
                  pmf + fromFallback);
      }
      return;
    }
    if (l.count == 0) {  // all from the fallback (truncated: its pmfs as they are, as mix(l, ...) gives them)
      sampleFallbackBlock(l, u, n, emitter, pmf);
      if (mode_ != Mode::Truncated)
        for (int j = 0; j < n; ++j) pmf[j] = mix(pmf[j], pmf[j], fM, fUni);
      return;
    }
    // The fallback's ones drawn with their fallback pmfs (their boxes prefetched), then those
    // from R(x) (p_R by their position in R(x), without the box test) while the boxes arrive,
    // then the fallback's box tests.
    const int fromFallback = int(std::min<uint32_t>(uint32_t(n), nUni > i0 ? nUni - i0 : 0u));
    float pFallback[kMaxSampleBlock];
    sampleFallbackBlock(l, u, fromFallback, emitter, pFallback);
    for (int j = 0; j < fromFallback; ++j) __builtin_prefetch(&boxes_[emitter[j]]);
    int j = fromFallback;
    if (j < n && !simd::drawFromList(l.relevant, l.index, u + j, n - j, emitter + j, pmf + j))
      for (int k = j; k < n; ++k) {
        const uint32_t at = l.index.sample(u[k]);
        emitter[k] = l.relevant[at], pmf[k] = l.index.pmf(at);
      }
    for (int k = 0; k < fromFallback; ++k) pmf[k] = mix(relevantPmf(l, emitter[k]), pFallback[k], fM, fUni);
    if (j == n || mode_ == Mode::Truncated) return;
    if (fallback_ == Fallback::Uniform) {
      // The fallback's pmfs first, then the mixture in a loop that vectorises.
      float pF[kMaxSampleBlock];
      uniform_.pmfBlock(emitter + j, n - j, pF);
      for (int k = j; k < n; ++k) pmf[k] = mix(pmf[k], pF[k - j], fM, fUni);
      return;
    }
    for (; j < n; ++j) pmf[j] = mix(pmf[j], fallbackPmf(l, emitter[j]), fM, fUni);
  }
  /// pmf(l, e, M) of every emitter (n of them) in one table (sourcePmfTable), for small sets:
  /// the scratch's, padded with zeros (SmallScratch).
  const float* pmfs(const Local& l, uint32_t M, uint32_t n) const {
    static_assert(kSmallSet + simd::kShortList >= (kSmallSet + 15) / 16 * 16, "readable to n rounded up to 16");
    return l.small && n == n_ ? smallTable(l, M, uniformCount(l, M)) : nullptr;
  }
  /// The (mixture) pmf of emitter e for a candidate of a pixel with state l.
  float pmf(const Local& l, uint32_t e, uint32_t M) const {
    const float pF = fallbackPmf(l, e);
    return mix(l, l.count == 0 ? pF : relevantPmf(l, e), pF, M);
  }
  /// p_R(e): the probability that a candidate drawn from R(x) (not empty) is e.
  /// Uniform weighting: the pmf of e's position in R(x) (ListIndex, exact under the 2^24
  /// numbers; R(x) is sorted).
  float relevantPmf(const Local& l, uint32_t e) const {
    if (l.pR) return l.pR[e];
    if (!boxes_[e].contains(l.x)) return 0.0f;
    if (l.cdf) return boundWeight(e, l.x, l.n) / l.total;
    return l.index.pmf(uint32_t(std::lower_bound(l.relevant, l.relevant + l.count, e) - l.relevant));
  }
  /// An emitter of R(x) drawn by p_R.
  uint32_t sampleRelevant(const Local& l, float u) const {
    if (!l.cdf) return l.relevant[l.index.sample(u)];
    const float* end = l.cdf + l.count;
    const float* it = std::upper_bound(l.cdf, end, u * l.total);
    // Never an emitter of zero weight (one whose running sum does not grow).
    size_t i = std::min<size_t>(size_t(it - l.cdf), l.count - 1);
    while (i > 0 && l.cdf[i] == l.cdf[i - 1]) --i;
    return l.relevant[i];
  }
  /// Bound weighting's weight of emitter e at (x, n): the light tree's importance of e's leaf
  /// (light_tree.h: power x the cosines' bounds over the squared distance), zero only where e
  /// provably cannot light x.
  float boundWeight(uint32_t e, Vec3 x, Vec3 n) const {
    return lightTreeImportance(shareTree_->nodes()[shareTree_->leafOf(e)], TreeQuery{x, n, 0.0f, 1.0f});
  }
  /// Inside R(x) by boundWeight (`bvh.weighting`); builds the light tree the weights need.
  void setWeighting(Weighting w);
  /// ((M - n_uni) p_R + n_uni p_F) / M in defensive and adaptive mode (p_R = p_F where R(x) is
  /// empty), p_R when truncated.
  float mix(const Local& l, float pR, float pF, uint32_t M) const {
    if (mode_ == Mode::Truncated) return pR;
    return mix(pR, pF, float(M), float(uniformCount(l, M)));
  }
  /// mix() with M and n_uni as floats (sampleBlock forms them once per block).
  static float mix(float pR, float pF, float M, float nUni) { return ((M - nUni) * pR + nUni * pF) / M; }
  /// The candidates (the first ones of M) drawn from the fallback at l: round(share M), at least 1.
  uint32_t uniformCount(const Local& l, uint32_t M) const {
    if (mode_ == Mode::Truncated) return 0;
    return std::clamp(roundHalfUp(l.share * M), 1u, M);
  }
  /// std::lround(x) for 0 <= x < 2^32, inline: floor(x), one more where x - floor(x) >= 1/2
  /// (that difference is exact, so the result is lround's).
  static uint32_t roundHalfUp(double x) {
    const double f = std::floor(x);
    return uint32_t(f) + (x - f >= 0.5 ? 1u : 0u);
  }
  /// e's box holds x, so e is in R(x) and its pmf is positive there (with uniform weighting,
  /// where no emitter of R(x) has pmf zero).
  bool surelyReaches(const SurfacePoint& x, uint32_t e) const {
    return weighting_ == Weighting::Uniform && x.valid && boxes_[e].contains(x.x);
  }
  /// Defensive candidates reach every emitter that can light the point (where the fallback
  /// does); truncated ones only R(x) (or the fallback's when R(x) is empty).
  bool fullSupport() const { return mode_ != Mode::Truncated && fallbackFull_; }
  /// |R(x)| of one shading point into the scratch's statistics.
  void recordPoint(const Local& l, Scratch& s) const {
    ++s.points, s.relevantSum += l.count, s.empty += l.count == 0 ? 1 : 0;
    if (l.count > 0) s.shareSum += l.share;
    s.relevantMax = std::max<uint64_t>(s.relevantMax, l.count);
  }
  /// bvh_build_ms, bvh_boxes_ms and the relevant_* statistics of recordPoint.
  nlohmann::json stats(std::span<const Scratch* const> scratches) const;
  const std::vector<Box>& boxes() const { return boxes_; }

 private:
  /// Appends the boxes containing x to out in increasing emitter order, whatever the order of
  /// Embree's traversal.
  void sortedQuery(Vec3 x, std::vector<uint32_t>& out) const {
    const size_t first = out.size();
    query_->query(x, out);
    std::sort(out.begin() + ptrdiff_t(first), out.end());
  }
  /// c.bounds and c.stride from c.overlapping.
  void fillBounds(CubeList& c) const;
  /// The small-set path applies (see kSmallSet).
  bool smallSet() const { return small_; }
  /// Decides smallSet() for the current weighting and fallback, and makes its tables.
  void chooseSmallSet();
  /// prepareBoxes() for small sets: R(x) by testing every box, and p_R of every emitter (as
  /// relevantPmf gives it; the last point's where R(x) is the same).
  void prepareSmall(const SurfacePoint& sp, Scratch& scratch, Local& l) const {
    SmallScratch& s = scratch.small;
    l.x = sp.x;
    uint32_t* list = s.list.data();
    l.count = containing(all_, sp.x, list);
    uint64_t mask = 0;
    for (uint32_t i = 0; i < l.count; ++i) mask |= uint64_t(1) << list[i];
    if (!s.filled || s.mask != mask) {
      std::fill_n(s.pR.data(), n_, 0.0f);
      if (l.count > 0) {
        s.index = ListIndex(l.count);
        s.index.pmfs([&](uint32_t i, float p) { s.pR[list[i]] = p; });
      }
      s.mask = mask, s.filled = true, s.tableFilled = false;
    }
    l.relevant = list, l.pR = s.pR.data(), l.small = &s;
    if (l.count > 0) l.index = s.index;
  }
  /// simd::shortList (the first fromAll draws uniform over all emitters, the others from the
  /// list), or the same values one by one.
  void drawShort(const uint32_t* list, uint32_t count, int fromAll, const float* table, const float* u, int n,
                 uint32_t* emitter, float* pmf) const {
    if (n <= 0 || simd::shortList(list, count, fromAll, n_, table, n_, u, n, emitter, pmf)) return;
    for (int j = 0; j < n; ++j)
      pmf[j] = table[emitter[j] = j < fromAll ? uniformIndexOf(u[j], n_) : list[uniformIndexOf(u[j], count)]];
  }
  /// The table of pmf(l, e, M) of every emitter e (smallSet(); l the scratch's last point,
  /// nUni = uniformCount(l, M)): mix() of p_R (l.pR) and p_F (the fallback's, the same at every
  /// point), in sampleBlock's expression; made where the last one was for another R(x), n_uni or
  /// M.
  const float* smallTable(const Local& l, uint32_t M, uint32_t nUni) const {
    SmallScratch& s = *l.small;
    if (s.tableFilled && s.tableUni == nUni && s.tableM == M) return s.table.data();
    const float fM = float(M), fUni = float(nUni);
    const float* pF = smallFallback_.data();
    const float* pR = l.count == 0 ? pF : l.pR;  // pmf(): p_R = p_F where R(x) is empty
    float* table = s.table.data();
    if (mode_ == Mode::Truncated)
      for (uint32_t e = 0; e < n_; ++e) table[e] = pR[e];
    else
      for (uint32_t e = 0; e < n_; ++e) table[e] = mix(pR[e], pF[e], fM, fUni);
    s.tableUni = nUni, s.tableM = M, s.tableFilled = true;
    return table;
  }
  /// The shared list of `cube`, or a region query made into the shared cache; null where it is
  /// made into `own` instead (the cache full, or the thread listing alone).
  const CubeList* cubeList(const std::array<int32_t, 3>& cube, CubeList& own, Scratch& scratch) const;
  /// Bound weighting: l's running sums of R(x)'s weights (in R(x)'s order) into the scratch.
  void weigh(Local& l, Vec3 n, Scratch& scratch) const {
    scratch.cdf.resize(l.count);
    float sum = 0;
    for (uint32_t i = 0; i < l.count; ++i) scratch.cdf[i] = sum += boundWeight(l.relevant[i], l.x, n);
    l.n = n;
    if (sum > 0 && std::isfinite(sum)) l.cdf = scratch.cdf.data(), l.total = sum;
  }
  /// Adaptive mode: the fallback share s of x's grid cube (cached in the scratch).
  double adaptiveShare(Vec3 x, Scratch& scratch) const;
  uint32_t sampleFallback(const Local& l, float u) const {
    uint32_t e;
    float pF;
    sampleFallbackBlock(l, &u, 1, &e, &pF);
    return e;
  }
  /// The fallback's emitters for u[0..n), with each one's fallbackPmf (the fallback's own draw
  /// gives the same bits).
  void sampleFallbackBlock(const Local& l, const float* u, int n, uint32_t* emitter, float* pF) const {
    if (n <= 0) return;
    if (fallback_ == Fallback::Power) return power_->sampleBlock(u, n, emitter, pF);
    if (fallback_ == Fallback::Grid) return grid_->sampleBlock(l.grid, 0, 1, u, n, emitter, pF);
    if (fallback_ == Fallback::Tiles) return tiles_->sampleBlock(l.tile, 0, 1, u, n, emitter, pF);
    if (fallback_ == Fallback::Tree) return tree_->sampleBlock(l.tree, 0, 1, u, n, emitter, pF);
    uniform_.sampleBlock(u, n, emitter, pF);
  }
  float fallbackPmf(const Local& l, uint32_t e) const {
    if (fallback_ == Fallback::Power) return power_->pmf(e);
    if (fallback_ == Fallback::Grid) return grid_->pmf(l.grid, e, 1);
    if (fallback_ == Fallback::Tiles) return tiles_->pmf(l.tile, e, 1);  // every entry's marginal pmf
    if (fallback_ == Fallback::Tree) return tree_->pmf(l.tree, e, 1);
    return uniform_.pmf(e);
  }
  /// The emitters of c.overlapping whose box contains x, in their order, into out (room for
  /// c.overlapping.size() ids; the SIMD kernel tests a vector of boxes at once and compresses
  /// the ids that pass, the same list either way); returns their number.
  uint32_t containing(const CubeList& c, Vec3 x, uint32_t* out) const;

  /// The two-level query's groups: emitters by animation (the static ones last), with local
  /// bounds that contain the world box at every pose of the animation.
  std::unique_ptr<BoxQuery> twoLevelQuery() const;
  std::vector<Affine> groupPoses() const;

  const EmitterSet& set_;
  const RayTracer& tracer_;
  InfluenceOptions opt_;
  Update update_ = Update::Rebuild;
  uint32_t n_;
  Mode mode_;
  double fraction_;
  std::vector<Box> boxes_;
  /// Each emitter's centroid and squared bounding radius (Emitter::boundingRadius; nearEmitter).
  struct Sphere {
    Vec3 centre;
    float radius2;
  };
  std::vector<Sphere> spheres_;
  void makeSpheres();
  std::unique_ptr<BoxQuery> query_;
  // Small sets (smallSet()): every box (all emitters' ids and rows for simd::boxesContaining),
  // and the fallback's pmfs (the same at every point).
  bool allowSmall_ = true, small_ = false;  // bvh.small; the small-set path applies
  CubeList all_;
  std::vector<float> smallFallback_;
  float cell_ = 0;        // side of the cache's cubes (0: no cache)
  double invCell_ = 0;    // 1 / cell_
  GridCells shareCells_;  // adaptive mode: the cubes of s(x) (side 1 without boxes)
  double boxesMs_ = 0, buildMs_ = 0;
  Fallback fallback_ = Fallback::Uniform;
  Weighting weighting_ = Weighting::Uniform;
  bool stratify_ = false;     // candidates.stratify
  bool fallbackFull_ = true;  // the fallback reaches every emitter
  EmitterSelector uniform_;   // the uniform fallback, exact pmfs (UniformIndex)
  std::unique_ptr<EmitterSelector> power_;
  std::unique_ptr<GridSource> grid_;
  std::unique_ptr<TileSource> tiles_;
  std::unique_ptr<TreeSource> tree_;
  std::unique_ptr<LightTree> shareTree_;  // adaptive mode and bound weighting: the importance behind s(x), the weights
  // Adaptive mode: s of every cube met so far, behind the scratches' caches. s is a function of
  // the cube and the emitters alone, so the threads share it and it lasts until the emitters move.
  struct CubeHash {
    size_t operator()(const std::array<int32_t, 3>& c) const { return gridHash(c[0], c[1], c[2], 1); }
  };
  using ShareMap = tbb::concurrent_unordered_map<std::array<int32_t, 3>, double, CubeHash>;
  std::unique_ptr<ShareMap> shares_;
  // The shared cube lists (cell_ > 0), and their bytes.
  struct CubeCache {
    tbb::concurrent_unordered_map<std::array<int32_t, 3>, std::unique_ptr<const CubeList>, CubeHash> lists;
    std::atomic<size_t> bytes{0};
  };
  std::unique_ptr<CubeCache> cubes_;
  size_t cacheBytes_ = size_t(kCacheMb) << 20;
};
static_assert(CandidateSource<BvhSource>);

/// The source `candidates.source=bvh` names, from its keys.
BvhSource makeBvhSource(const EmitterSet& set, const RayTracer& tracer, Params& params);

}  // namespace restir
