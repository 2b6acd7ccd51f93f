#include "lights/light_tree.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <tbb/parallel_invoke.h>

#include "core/rng.h"

namespace restir {

namespace {
constexpr double kPiD = 3.14159265358979323846;

/// A cone of directions: axis w, half-angle theta (cosTheta = -1: every direction).
struct Cone {
  Vec3 w{0, 0, 1};
  double theta = 0;
  bool empty = true;
};

Vec3 rotateAbout(Vec3 v, Vec3 k, double angle) {  // Rodrigues, k a unit axis
  const double c = std::cos(angle), s = std::sin(angle);
  const Vec3 kxv = cross(k, v);
  const double kv = dot(k, v);
  return Vec3(float(v.x * c + kxv.x * s + k.x * kv * (1 - c)), float(v.y * c + kxv.y * s + k.y * kv * (1 - c)),
              float(v.z * c + kxv.z * s + k.z * kv * (1 - c)));
}

/// a becomes the smallest cone (of this construction) holding a and b, widened by a little so
/// that float rounding never leaves a normal outside. In place: where a holds b (most calls of
/// a build) nothing is copied.
void unite(Cone& a, const Cone& b) {
  if (b.empty) return;
  if (a.empty) {
    a = b;
    return;
  }
  // A cone of every direction holds the other (the tests below, without the arccosine).
  if (a.theta >= kPiD) return;
  if (b.theta >= kPiD) {
    a = b;
    return;
  }
  constexpr double kWiden = 1e-5;
  const double cosD = std::clamp(double(dot(a.w, b.w)), -1.0, 1.0);
  const double thetaD = std::acos(cosD);
  if (std::min(thetaD + b.theta, kPiD) <= a.theta) return;
  if (std::min(thetaD + a.theta, kPiD) <= b.theta) {
    a = b;
    return;
  }
  const double thetaO = (a.theta + thetaD + b.theta) / 2 + kWiden;
  const Vec3 axis = cross(a.w, b.w);
  if (thetaO >= kPiD || dot(axis, axis) < 1e-12f) {
    a.theta = kPiD;  // a.w kept
    return;
  }
  a.w = normalize(rotateAbout(a.w, normalize(axis), thetaO - kWiden - a.theta));
  a.theta = thetaO;
}

/// pbrt-v4's orientation measure of a cone of normals with emission spread pi/2.
double orientationMeasureOf(double thetaO) {
  const double thetaW = std::min(thetaO + kPiD / 2, kPiD);
  return 2 * kPiD * (1 - std::cos(thetaO)) + kPiD / 2 *
                                                 (2 * thetaW * std::sin(thetaO) - std::cos(thetaO - 2 * thetaW) -
                                                  2 * thetaO * std::sin(thetaO) + std::cos(thetaO));
}

/// orientationMeasureOf(c.theta), the two angles most cones have (one normal, every normal)
/// computed once.
double orientationMeasure(const Cone& c) {
  static const double kOne = orientationMeasureOf(0.0), kEvery = orientationMeasureOf(kPiD);
  if (c.theta == 0.0) return kOne;
  if (c.theta == kPiD) return kEvery;
  return orientationMeasureOf(c.theta);
}

double surfaceArea(const Box& b) {
  if (b.empty()) return 0;
  const Vec3 d = b.diagonal();
  return 2.0 * (double(d.x) * d.y + double(d.y) * d.z + double(d.z) * d.x);
}

/// What the build knows of a set of emitters.
struct Bounds {
  Box box;
  Cone cone;
  double phi = 0;
  bool twoSided = false;
  void add(const Bounds& o) {
    box.extend(o.box.lo), box.extend(o.box.hi);
    unite(cone, o.cone);
    phi += o.phi;
    twoSided |= o.twoSided;
  }
  double cost() const { return phi * surfaceArea(box) * orientationMeasure(cone); }
};

struct Item {
  Bounds b;
  Vec3 centroid;
  uint32_t emitter;
};

/// The depth-first build: a node's subtree of k leaves takes the 2k - 1 node slots from its
/// own index on (its first child the next one, its second 2 (leaves of the first) on), and its
/// leaves the leaf positions of its items, so subtrees of many emitters build side by side (TBB)
/// into the same arrays, and the tree is the same as one built in order.
class Builder {
 public:
  Builder(std::vector<Item>& items, std::vector<LightTreeNode>& nodes, std::vector<uint32_t>& leafOf)
      : items_(items), nodes_(nodes), leafOf_(leafOf) {}

  /// Builds items[begin, end) into node `index` (under `parent`) and the slots after it; returns
  /// the subtree's depth below `depth`.
  uint32_t build(size_t begin, size_t end, uint32_t index, uint32_t parent, uint32_t depth) {
    Bounds all;
    Box centroids;
    for (size_t i = begin; i < end; ++i) all.add(items_[i].b), centroids.extend(items_[i].centroid);
    LightTreeNode& nd = nodes_[index];
    nd = node(all, parent);
    nd.firstLeaf = uint32_t(begin);
    nd.leafCount = uint32_t(end - begin);
    if (end - begin == 1) {
      nd.flags |= LightTreeNode::kLeaf;
      nd.second = items_[begin].emitter;
      leafOf_[items_[begin].emitter] = index;
      return depth;
    }
    const size_t mid = split(begin, end, centroids);
    const uint32_t second = index + 2 * uint32_t(mid - begin);
    nd.second = second;
    uint32_t d0 = 0, d1 = 0;
    auto first = [&] { d0 = build(begin, mid, index + 1, index, depth + 1); };
    auto other = [&] { d1 = build(mid, end, second, index, depth + 1); };
    if (end - begin >= kParallelItems)
      tbb::parallel_invoke(first, other);
    else
      first(), other();
    return std::max(d0, d1);
  }

 private:
  /// Subtrees of at least this many emitters build their two halves as parallel tasks.
  static constexpr size_t kParallelItems = 2048;
  static LightTreeNode node(const Bounds& b, uint32_t parent) {
    LightTreeNode n;
    n.lo = b.box.lo, n.hi = b.box.hi;
    n.w = b.cone.w;
    n.cosO = b.cone.theta >= kPiD ? -1.0f : float(std::cos(b.cone.theta));
    n.phi = float(b.phi);
    n.second = 0;
    n.parent = parent;
    n.flags = b.twoSided ? LightTreeNode::kTwoSided : 0;
    return n;
  }

  /// The surface area orientation heuristic's split of items[begin, end) (12 buckets per
  /// axis, Conty Estevez and Kulla 2018); the middle by count where centroids coincide.
  size_t split(size_t begin, size_t end, const Box& centroids) {
    constexpr int kBuckets = 12;
    const Vec3 extent = centroids.diagonal();
    const float maxExtent = std::max(extent.x, std::max(extent.y, extent.z));
    double bestCost = INFINITY;
    int bestAxis = -1, bestSplit = -1;
    auto bucketOf = [&](const Item& it, int a) {
      const int b = int(kBuckets * (it.centroid[a] - centroids.lo[a]) / extent[a]);
      return std::clamp(b, 0, kBuckets - 1);
    };
    for (int a = 0; a < 3; ++a) {
      if (!(extent[a] > 0)) continue;
      Bounds bucket[kBuckets];
      for (size_t i = begin; i < end; ++i) bucket[bucketOf(items_[i], a)].add(items_[i].b);
      Bounds below[kBuckets];
      Bounds acc;
      for (int b = 0; b < kBuckets; ++b) acc.add(bucket[b]), below[b] = acc;
      acc = Bounds();
      const double kr = maxExtent / extent[a];  // favours splitting long axes
      for (int b = kBuckets - 1; b > 0; --b) {
        acc.add(bucket[b]);
        if (below[b - 1].phi == 0 && below[b - 1].box.empty()) continue;
        if (acc.box.empty()) continue;
        const double cost = kr * (below[b - 1].cost() + acc.cost());
        if (cost < bestCost) bestCost = cost, bestAxis = a, bestSplit = b;
      }
    }
    size_t mid = begin;
    if (bestAxis >= 0) {
      auto it = std::partition(items_.begin() + ptrdiff_t(begin), items_.begin() + ptrdiff_t(end),
                               [&](const Item& item) { return bucketOf(item, bestAxis) < bestSplit; });
      mid = size_t(it - items_.begin());
    }
    if (mid == begin || mid == end) {  // no useful split: halves by count
      mid = (begin + end) / 2;
      const int a = extent.x >= extent.y && extent.x >= extent.z ? 0 : (extent.y >= extent.z ? 1 : 2);
      std::nth_element(items_.begin() + ptrdiff_t(begin), items_.begin() + ptrdiff_t(mid),
                       items_.begin() + ptrdiff_t(end), [&](const Item& p, const Item& q) {
                         return p.centroid[a] < q.centroid[a] ||
                                (p.centroid[a] == q.centroid[a] && p.emitter < q.emitter);
                       });
    }
    return mid;
  }

  std::vector<Item>& items_;
  std::vector<LightTreeNode>& nodes_;
  std::vector<uint32_t>& leafOf_;
};

/// cos(max(0, a - b)) and sin(max(0, a - b)) from the angles' sines and cosines.
inline float cosSubClamped(float sinA, float cosA, float sinB, float cosB) {
  return cosA >= cosB ? 1.0f : cosA * cosB + sinA * sinB;
}
inline float sinSubClamped(float sinA, float cosA, float sinB, float cosB) {
  return cosA >= cosB ? 0.0f : sinA * cosB - cosA * sinB;
}
}  // namespace

float lightTreeImportance(const LightTreeNode& nd, const TreeQuery& q) {
  // Slack on the zero tests (cosines), so that float rounding never cuts an emitter that
  // lights the query, and the least cosine a node that may light it is weighted with.
  constexpr float kSlack = 1e-3f, kFloor = 1e-3f;
  if (!(nd.phi > 0)) return 0.0f;
  const Vec3 c = (nd.lo + nd.hi) * 0.5f, half = (nd.hi - nd.lo) * 0.5f;
  // Every direction between the node's bounds and the query's points lies within theta_b of
  // the line between their centres: sin theta_b = (r + R) / d.
  const float r = std::sqrt(dot(half, half)) + q.radius, r2 = r * r;
  const Vec3 d = q.x - c;
  const float d2 = dot(d, d);
  if (d2 <= r2 * 1.0001f) return nd.phi / std::max(r2, 1e-12f);  // overlapping: every angle
  const float sin2B = r2 / d2, sinB = std::sqrt(sin2B), cosB = std::sqrt(std::max(0.0f, 1.0f - sin2B));
  const float invD = 1.0f / std::sqrt(d2);
  const Vec3 wi = d * invD;  // from the node to the query
  // The emitters' side: theta' = max(0, theta_w - theta_o - theta_b) from an emitter normal.
  float cosW = dot(nd.w, wi);
  if (nd.flags & LightTreeNode::kTwoSided) cosW = std::fabs(cosW);
  const float sinW = std::sqrt(std::max(0.0f, 1.0f - cosW * cosW));
  const float cosO = nd.cosO, sinO = std::sqrt(std::max(0.0f, 1.0f - cosO * cosO));
  const float cosX = cosSubClamped(sinW, cosW, sinO, cosO), sinX = sinSubClamped(sinW, cosW, sinO, cosO);
  const float cosP = cosSubClamped(sinX, cosX, sinB, cosB);
  if (cosP <= -kSlack) return 0.0f;  // behind every emitter (emission spread pi/2)
  // The query's side: theta_i' = max(0, theta_i - theta_b - theta_n) from a query normal.
  const float cosI = -dot(q.n, wi), sinI = std::sqrt(std::max(0.0f, 1.0f - cosI * cosI));
  float cosIp = cosSubClamped(sinI, cosI, sinB, cosB);
  if (q.cosN < 1.0f) {
    const float sinIp = sinSubClamped(sinI, cosI, sinB, cosB), sinN = std::sqrt(std::max(0.0f, 1.0f - q.cosN * q.cosN));
    cosIp = cosSubClamped(sinIp, cosIp, sinN, q.cosN);
  }
  if (cosIp <= -kSlack) return 0.0f;                     // below the horizon
  const float dist = std::max(d2 * invD - q.radius, r);  // the nearest the query comes, at least r
  return nd.phi * std::max(cosP, kFloor) * std::max(cosIp, kFloor) / (dist * dist);
}

namespace {
/// The bounds of one emitter: its triangle's box, the cone of its one normal, its power.
Bounds emitterBounds(const Emitter& e) {
  Bounds b;
  b.box.extend(e.p0), b.box.extend(e.p0 + e.e1), b.box.extend(e.p0 + e.e2);
  b.cone.w = e.n, b.cone.theta = 0, b.cone.empty = false;
  b.phi = e.power();
  b.twoSided = e.twoSided();
  return b;
}
}  // namespace

LightTree::LightTree(const EmitterSet& set) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = set.size();
  std::vector<Item> items(n);
  for (size_t i = 0; i < n; ++i) {
    Item& it = items[i];
    it.b = emitterBounds(set.emitters[i]);
    it.centroid = (it.b.box.lo + it.b.box.hi) * 0.5f;
    it.emitter = uint32_t(i);
  }
  leafOf_.assign(n, 0);
  if (n > 0) {
    nodes_.assign(2 * n - 1, LightTreeNode{});
    depth_ = Builder(items, nodes_, leafOf_).build(0, n, 0, UINT32_MAX, 0);
  }
  // Leaf order: the leaves in node order are the emitters' positions.
  leafPos_.assign(n, 0);
  leafEmitter_.assign(n, 0);
  for (const LightTreeNode& nd : nodes_)
    if (nd.leaf()) leafPos_[nd.second] = nd.firstLeaf, leafEmitter_[nd.firstLeaf] = nd.second;
  buildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void LightTree::refit(const EmitterSet& set) {
  const auto t0 = std::chrono::steady_clock::now();
  // Children come after their parents (depth-first order): from the last node back, a leaf
  // takes its emitter's bounds, an interior node the union of its two children's.
  std::vector<Bounds> b(nodes_.size());
  for (size_t k = nodes_.size(); k-- > 0;) {
    LightTreeNode& nd = nodes_[k];
    if (nd.leaf()) {
      b[k] = emitterBounds(set.emitters[nd.second]);
    } else {
      b[k] = b[k + 1];
      b[k].add(b[nd.second]);
    }
    nd.lo = b[k].box.lo, nd.hi = b[k].box.hi;
    nd.w = b[k].cone.w;
    nd.cosO = b[k].cone.theta >= kPiD ? -1.0f : float(std::cos(b[k].cone.theta));
    nd.phi = float(b[k].phi);
    nd.flags = (nd.flags & LightTreeNode::kLeaf) | (b[k].twoSided ? LightTreeNode::kTwoSided : 0);
  }
  buildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void LightTree::childProbabilities(uint32_t node, const TreeQuery& q, float& p0, float& p1, float& i0,
                                   float& i1) const {
  const LightTreeNode& c0 = nodes_[node + 1];
  const LightTreeNode& c1 = nodes_[nodes_[node].second];
  i0 = lightTreeImportance(c0, q), i1 = lightTreeImportance(c1, q);
  float w0 = i0, w1 = i1;
  if (!(w0 + w1 > 0)) w0 = c0.phi, w1 = c1.phi;
  if (!(w0 + w1 > 0)) w0 = w1 = 1.0f;
  const float sum = w0 + w1;
  p0 = w0 / sum, p1 = w1 / sum;
}

uint32_t LightTree::descend(const TreeQuery& q, uint64_t word, float& pmf) const {
  constexpr double kRefresh = 0x1p-40;  // take fresh bits once the path's choices used 40
  double u = double(word >> 11) * 0x1p-53, used = 1.0;
  uint32_t node = 0, level = 0;
  pmf = 1.0f;
  while (!nodes_[node].leaf()) {
    float p0, p1;
    childProbabilities(node, q, p0, p1);
    if (u < double(p0)) {
      u = u / double(p0), used *= p0, pmf *= p0, node = node + 1;
    } else {
      u = (u - double(p0)) / double(p1), used *= p1, pmf *= p1, node = nodes_[node].second;
    }
    u = std::min(u, 1.0 - 0x1p-53);
    ++level;
    if (used < kRefresh) {
      u = double(mix64(word ^ (uint64_t(level) * Sampler::kDimStep)) >> 11) * 0x1p-53;
      used = 1.0;
    }
  }
  return nodes_[node].second;
}

float LightTree::descentPmf(const TreeQuery& q, uint32_t e) const {
  // The path from the root to e's leaf, then its choices top-down, as descend() multiplies them.
  uint32_t stackPath[128];
  std::vector<uint32_t> heapPath;
  uint32_t* path = stackPath;
  if (depth_ >= 128) heapPath.resize(depth_ + 1), path = heapPath.data();
  int count = 0;
  for (uint32_t node = leafOf_[e]; node != UINT32_MAX; node = nodes_[node].parent) path[count++] = node;
  float p = 1.0f;
  for (int k = count - 1; k > 0; --k) {
    float p0, p1;
    childProbabilities(path[k], q, p0, p1);
    p *= path[k - 1] == path[k] + 1 ? p0 : p1;
  }
  return p;
}

bool LightTree::descentReaches(const TreeQuery& q, uint32_t e) const {
  // A choice has probability zero only where the chosen child has no importance and its sibling
  // has some (or, where neither has, no power and its sibling some).
  for (uint32_t node = leafOf_[e]; nodes_[node].parent != UINT32_MAX; node = nodes_[node].parent) {
    if (lightTreeImportance(nodes_[node], q) > 0) continue;
    const uint32_t parent = nodes_[node].parent;
    const uint32_t sibling = node == parent + 1 ? nodes_[parent].second : parent + 1;
    if (lightTreeImportance(nodes_[sibling], q) > 0) return false;
    if (!(nodes_[node].phi > 0) && nodes_[sibling].phi > 0) return false;
  }
  return true;
}

void LightTree::buildCut(const TreeQuery& q, int size, LightCut& cut, LightCut::Heap& heap) const {
  cut.clear();
  heap.clear();
  if (nodes_.empty()) return;
  // Max-heap of (P, node) of the nodes still to split; leaves and the rest go to the cut, with
  // the importance their parent's split evaluated.
  heap.push_back({1.0f, 0u, -1.0f});
  int total = 1;
  auto finish = [&](const LightCut::Pending& n) {
    if (!(n.P > 0)) return;
    const float I = n.importance >= 0 ? n.importance : lightTreeImportance(nodes_[n.node], q);
    cut.entries.push_back({nodes_[n.node].firstLeaf, nodes_[n.node].leafCount, n.node, n.P, 0.0f, I});
  };
  while (!heap.empty()) {
    std::pop_heap(heap.begin(), heap.end());
    const LightCut::Pending n = heap.back();
    heap.pop_back();
    if (nodes_[n.node].leaf() || total >= size) {
      finish(n);
      continue;
    }
    float p0, p1, i0, i1;
    childProbabilities(n.node, q, p0, p1, i0, i1);
    for (const LightCut::Pending child :
         {LightCut::Pending{n.P * p0, n.node + 1, i0}, LightCut::Pending{n.P * p1, nodes_[n.node].second, i1}}) {
      if (!(child.P > 0)) continue;  // a child the descent never reaches
      heap.push_back(child);
      std::push_heap(heap.begin(), heap.end());
    }
    ++total;
  }
  // Sorted by leaf range, for cutPmf's search; the cdf in that order.
  std::sort(cut.entries.begin(), cut.entries.end(),
            [](const LightCut::Entry& a, const LightCut::Entry& b) { return a.firstLeaf < b.firstLeaf; });
  float sum = 0;
  for (LightCut::Entry& e : cut.entries) e.cdf = sum += e.P, cut.first.push_back(e.firstLeaf);
}

uint32_t LightTree::sampleCut(const LightCut& cut, uint64_t word, float& pmf) const {
  // 1. The cut node, by P (the cut's total may differ from 1 by rounding).
  const auto& entries = cut.entries;
  const float total = entries.back().cdf;
  const float u1 = float(double(word >> 32) * 0x1p-32) * total;
  size_t k = size_t(std::upper_bound(entries.begin(), entries.end(), u1,
                                     [](float u, const LightCut::Entry& e) { return u < e.cdf; }) -
                    entries.begin());
  k = std::min(k, entries.size() - 1);
  const LightCut::Entry& c = entries[k];
  // 2. The emitter in the node, uniformly (by power would cost a search per candidate).
  pmf = c.P / total / float(c.leafCount);
  return emitterInNode(c, word);
}

int LightTree::cutEntryOf(const LightCut& cut, uint32_t e) const {
  const size_t n = cut.first.size();
  if (n == 0) return -1;
  const uint32_t pos = leafPos_[e];
  // The last cut node starting at or before pos, if its range holds pos: in a small cut (as
  // the grid's and the adaptive share's), the count of starts at or before pos, a loop without
  // branches that vectorises; in a large one, a binary search.
  size_t at;
  if (n <= kLinearCut) {
    uint32_t before = 0;
    for (size_t i = 0; i < n; ++i) before += uint32_t(cut.first[i] <= pos);
    if (before == 0) return -1;
    at = before - 1;
  } else {
    size_t lo = 0, hi = n;
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      (cut.first[mid] <= pos ? lo : hi) = mid;
    }
    at = lo;
  }
  const LightCut::Entry& c = cut.entries[at];
  return pos < c.firstLeaf || pos >= c.firstLeaf + c.leafCount ? -1 : int(at);
}

float LightTree::cutPmf(const LightCut& cut, uint32_t e) const {
  const int k = cutEntryOf(cut, e);
  if (k < 0) return 0.0f;
  return cut.entries[size_t(k)].P / cut.entries.back().cdf / float(cut.entries[size_t(k)].leafCount);
}

}  // namespace restir
