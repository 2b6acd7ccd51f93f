#include "lights/grid_source.h"

#include "core/rng.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <tbb/concurrent_hash_map.h>

namespace restir {

namespace {
/// The direction of normal n: its major axis and sign (0..5: +x, -x, +y, -y, +z, -z).
int directionOf(Vec3 n) {
  const float ax = std::fabs(n.x), ay = std::fabs(n.y), az = std::fabs(n.z);
  if (ax >= ay && ax >= az) return n.x >= 0 ? 0 : 1;
  if (ay >= az) return n.y >= 0 ? 2 : 3;
  return n.z >= 0 ? 4 : 5;
}
/// Every unit normal of a direction lies within acos(1/sqrt(3)) of its axis (less a margin
/// for rounding).
constexpr float kDirectionCos = 0.57735027f - 1e-4f;
}  // namespace

struct GridSource::Cells {
  struct HashCompare {
    static size_t hash(const CellKey& c) {
      return size_t(mix64(uint64_t(uint32_t(c.i)) ^ uint64_t(uint32_t(c.j)) << 21 ^ uint64_t(uint32_t(c.k)) << 42 ^
                          uint64_t(uint32_t(c.direction)) << 61));
    }
    static bool equal(const CellKey& a, const CellKey& b) { return a == b; }
  };
  tbb::concurrent_hash_map<CellKey, std::unique_ptr<Cell>, HashCompare> map;
};

GridSource::GridSource(const EmitterSet& set, double cell, int cut)
    : tree_(set), cutSize_(cut), cells_(std::make_unique<Cells>()) {
  if (!(cell > 0)) {
    Box b;
    for (const Emitter& e : set.emitters) b.extend(e.p0), b.extend(e.p0 + e.e1), b.extend(e.p0 + e.e2);
    cell = b.empty() ? 1.0 : std::max(1e-6, double(length(b.diagonal())) / 128.0);
  }
  cellOf_ = GridCells(cell);
}
GridSource::GridSource(GridSource&&) noexcept = default;
GridSource::~GridSource() = default;

void GridSource::build(const CellKey& key, Cell& c, LightCut::Heap& heap) const {
  // The query: every point of the cell (its bounding sphere, a little wider), every normal of
  // the direction's cone.
  static const Vec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  TreeQuery q;
  const double cell = cellOf_.side;
  q.x = Vec3(float((key.i + 0.5) * cell), float((key.j + 0.5) * cell), float((key.k + 0.5) * cell));
  q.radius = float(cell * 0.8660254 * 1.001 + 1e-6 * (std::fabs(q.x.x) + std::fabs(q.x.y) + std::fabs(q.x.z)));
  q.n = axes[key.direction];
  q.cosN = kDirectionCos;
  tree_.buildCut(q, cutSize_, c.cut, heap);
  std::vector<double> w(c.cut.entries.size());
  for (size_t k = 0; k < w.size(); ++k) w[k] = c.cut.entries[k].P;
  c.alias = AliasTable(w);
}

const GridSource::Cell& GridSource::cellOf(const CellKey& key, Scratch& s) const {
  decltype(cells_->map)::const_accessor found;
  if (cells_->map.find(found, key)) return *found->second;
  found.release();
  decltype(cells_->map)::accessor made;
  if (cells_->map.insert(made, key)) {  // this thread makes it; others asking for it wait
    const auto t0 = std::chrono::steady_clock::now();
    auto c = std::make_unique<Cell>();
    build(key, *c, s.heap);
    made->second = std::move(c);
    ++s.built;
    s.buildNs +=
        uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count());
  }
  return *made->second;
}

GridSource::Local GridSource::prepare(const SurfacePoint& sp, Scratch& s) const {
  const CellKey key{cellOf_(sp.x.x), cellOf_(sp.x.y), cellOf_(sp.x.z), directionOf(sp.n)};
  Scratch::Front& f = s.front[gridHash(key.i, key.j, key.k, uint32_t(key.direction)) & (kFrontCells - 1)];
  if (!(f.key == key) || f.cell == nullptr) f.key = key, f.cell = &cellOf(key, s);
  return {f.cell};
}

void GridSource::sampleBlockWords(const Local& l, uint32_t, uint32_t, const uint64_t* words, int n, uint32_t* emitter,
                                  float* pmf) const {
  // 1. The cut nodes from the alias table (24 bits of each word), all n at once; the numbers
  //    in pmf[] until step 2 writes the pmfs over them.
  float pNode[kMaxSampleBlock];
  uint32_t k[kMaxSampleBlock];
  for (int j = 0; j < n; ++j) pmf[j] = float(double(words[j] >> 40) * 0x1p-24);
  l.cell->alias.sampleBlock(pmf, n, k, pNode);
  // 2. The emitter in each node uniformly (32 bits).
  const auto& entries = l.cell->cut.entries;
  for (int j = 0; j < n; ++j) {
    const LightCut::Entry& c = entries[k[j]];
    emitter[j] = tree_.emitterInNode(c, words[j]);
    pmf[j] = pNode[j] / float(c.leafCount);
  }
}

void GridSource::sampleBlock(const Local& l, uint32_t i0, uint32_t M, const float* u, int n, uint32_t* emitter,
                             float* pmf) const {
  uint64_t words[64];
  wordsOfUniforms(u, n, words);
  sampleBlockWords(l, i0, M, words, n, emitter, pmf);
}

float GridSource::pmf(const Local& l, uint32_t e, uint32_t) const {
  const int k = tree_.cutEntryOf(l.cell->cut, e);
  if (k < 0) return 0.0f;
  return l.cell->alias.pmf(uint32_t(k)) / float(l.cell->cut.entries[size_t(k)].leafCount);
}

nlohmann::json GridSource::stats(std::span<const Scratch* const> scratches) const {
  uint64_t built = 0, ns = 0;
  for (const Scratch* s : scratches) built += s->built, ns += s->buildNs;
  return {{"tree_build_ms", tree_.buildMs()},
          {"grid_cell", cellOf_.side},
          {"grid_cells", cells_->map.size()},
          {"grid_cells_built", built},
          {"grid_build_ms", double(ns) * 1e-6}};
}

GridSource makeGridSource(const EmitterSet& set, const RayTracer&, Params& params) {
  return GridSource(set, params.getFloat("grid.cell", 0.0, 0.0, 1e30), int(params.getInt("grid.cut", 32, 1, 4096)));
}

}  // namespace restir
