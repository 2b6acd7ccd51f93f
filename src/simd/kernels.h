// The SIMD kernels, each written once over Google Highway (simd/*_kernel.cpp) and compiled for
// every target of the architecture; the best target the CPU has runs (simd/targets.h).
//
// Every kernel does what a piece of scalar code of the renderer does, with the same
// operations in the same order, and returns false, having done nothing, where that scalar code
// must run instead: when `scalar` is pinned, or where an input is beyond the kernel's 32-bit
// gather indices. Callers keep their scalar code beside the call; the tests run every target
// against it, bit for bit.
#pragma once
#include <cstddef>
#include <cstdint>

namespace restir {
struct Emitter;
enum class TargetChannels : uint8_t;
struct SurfacePoint;
struct NeighbourKey;
struct Reservoir;
struct CombineLanes;
class ListIndex;
struct NeighbourLanes;
}  // namespace restir

namespace restir::simd {

// --- sampling (stream_kernel.cpp) ---

/// h[i] = Sampler::hash(key, d0 + i) for i < n.
bool hashes(uint64_t key, uint32_t d0, int n, uint64_t* h);

/// StreamingLanes::stream: candidates j < n with weights w[j * 16 + l] and keep numbers
/// u[j * 16 + l] through the 16 lanes' running sums wSum[l] and choices kept[l].
bool streamLanes(const float* w, const float* u, int n, float* wSum, int32_t* kept);

/// A block of nb candidates' numbers from their 2 nb hashes (restir.h drawCandidates): candidate j
/// takes uE[j] = first(h[2j]) (its emitter), uR[j] = second(h[2j + 1]) (its keep test) and the
/// barycentrics (bx[j], by[j]) = sampleTriangleUniform(second(h[2j]), first(h[2j + 1])).
bool candidateNumbers(const uint64_t* h, int nb, float* uE, float* bx, float* by, float* uR);

/// Stratified numbers (candidates.stratify): out[j] = stratumOf(u[j], k0 + j, invN) for j < n
/// (core/sampling.h), the same bits.
bool strata(const float* u, uint32_t k0, double invN, int n, float* out);

/// RIS resampling weights w[j] = pHat[j] M^-1 area[j] / pmf[j] (pHat / (M p), p = pmf / area), 0
/// where pHat[j] <= 0.
bool risWeights(const float* pHat, const float* pmf, const float* area, float invM, int n, float* w);

/// The resampling weights of both techniques, w[j] = pHat[j] / (M (pmf[j] / area[j]) + N pB[j])
/// (the balance heuristic's pHat / (M p_L + N p_B), p_L = pmf / area), 0 where pHat[j] <= 0.
bool bothWeights(const float* pHat, const float* pmf, const float* area, const float* pB, float M, float N, int n,
                 float* w);

// --- the combination of reservoirs in lanes (combine_kernel.cpp) ---

/// combineLanes' (estimators/resampling.cpp) steps 1 and 2 for every slot of `in`: each lane's
/// sum of M over the inputs in use (Msum) and their count, sample[i][l] = 1 where slot i's
/// sample counts (in use, a sample, neither W nor M <= 0), pHat_q of it at the lane's receiver there
/// (pHatQ, 0 elsewhere); *evals the target evaluations (the samples that count).
bool combineInputs(const Emitter* emitters, TargetChannels target, const CombineLanes& in, float* Msum, float* count,
                   float (*pHatQ)[16], uint32_t (*sample)[16], uint64_t* evals);
/// combineLanes' step 4 for every slot: with each lane's keep numbers hashed from its stream
/// (in.key, in.dim, one dimension per input in use), w = m pHat_q W of the samples that count,
/// the running sums wSum, the kept slot (kept, -1: none) and its pHat_q (pHatY).
bool resampleSlots(const CombineLanes& in, const float (*m)[16], const float (*pHatQ)[16], const uint32_t (*sample)[16],
                   float* wSum, int32_t* kept, float* pHatY);

/// pairwiseLanes (estimators/reuse_pairwise.cpp) whole, in one pass: m[i][l], the pairwise MIS
/// weight of slot i's sample in lane l, from the lanes' inputs `in` (with their domains), each
/// lane's input count, pHat_q of each slot's sample (pHatQ) and the slots whose samples count
/// (sample), as LaneWeightContext holds them; *evals the target evaluations at the other slots'
/// domains (one per lane that takes the canonical sample there).
bool pairwiseLanes(const Emitter* emitters, TargetChannels target, const CombineLanes& in, const float* count,
                   const float (*pHatQ)[16], const uint32_t (*sample)[16], float (*m)[16], uint64_t* evals);

/// LaneWeightContext::target's lanes in the 16 lanes: on[l] = 1 where use[l], sample[l] and
/// M[l] > 0 (else 0), e[l] = emitter[l] there (else 0); *count the lanes on.
bool targetLanesOn(const uint32_t* use, const uint32_t* sample, const float* M, const uint32_t* emitter, uint32_t* on,
                   uint32_t* e, uint32_t* count);
/// out[l] = value[l] where on[l], else 0, in the 16 lanes (out may be value).
bool onLanes(const uint32_t* on, const float* value, float* out);

/// The 16 lanes' stream keys key[l] = Sampler::keyOf(FrameKey{frameKey}, pixel[l], sample).
bool laneKeys(uint64_t frameKey, const size_t* pixel, uint32_t sample, uint64_t* key);

/// sampleDiscOffsetsLanes (core/sampling.h) for lanes l < lanes <= 16: the k <= 64 disc points
/// of lane l from the hash of its stream (key[l], dim[l]) and the points' table (discTable(),
/// `size` points, a power of two) into (dx[i][l], dy[i][l]), the same values, and dim[l] one on;
/// the other lanes' entries untouched.
bool discOffsetsLanes(const uint64_t* key, uint32_t* dim, int lanes, int k, const float* table, uint32_t size,
                      float (*dx)[16], float (*dy)[16]);

// --- layout (transpose_kernel.cpp) ---

/// 16 rows of n floats (row l at in + l * stride) to n rows of 16: out[i * 16 + l] =
/// in[l * stride + i].
bool transposeRows16(const float* in, size_t stride, int n, float* out);

// --- target function (target_kernel.cpp) ---

/// pHat_sp(y_j) of targetPdf (sp valid) for the n samples (e[j], (bx[j], by[j])) of the
/// emitter records `emitters` of a set of `count`, and (where area is not null) the emitters'
/// areas, and (where pB is not null) the cosine lobe's density of each sample in area measure
/// (cosineLobeDensity in estimators/resampling.h, for the BSDF candidates' weights).
bool targetPdfs(const Emitter* emitters, size_t count, TargetChannels target, const SurfacePoint& sp, const uint32_t* e,
                const float* bx, const float* by, int n, float* pHat, float* area, float* pB = nullptr);

/// pHat of the 16 lanes' samples (e[l], (bx[l], by[l])) each at its own receiver: point
/// (x[0][l], x[1][l], x[2][l]), normal nrm and albedo likewise.
bool targetPdfLanes(const Emitter* emitters, size_t count, TargetChannels target, const uint32_t* e, const float* bx,
                    const float* by, const float (*x)[16], const float (*nrm)[16], const float (*albedo)[16],
                    float* pHat);

// --- reuse in lanes (lanes_kernel.cpp) ---

/// The neighbour test of reuse (restir.h similar()): cos between normals >= normalCos and
/// |depth difference| <= depthRel x the receiver's depth.
struct Similarity {
  float normalCos, depthRel;
};

/// loadReceivers (restir.h): lanes l < lanes of cl receive at points[pixel[l]] (points of an
/// image of `count`; every pixel[l] for l < 16 a pixel of it); depth[l] their depths where
/// depth is not null; *valid the mask of lanes with a surface.
bool loadReceivers(const SurfacePoint* points, size_t count, const size_t* pixel, int lanes, CombineLanes& cl,
                   float* depth, uint32_t* valid);

/// The previous frame's camera and image, for temporal reprojection (CameraModel::projectLane).
struct Reprojection {
  float origin[3], forward[3], right[3], up[3];
  float tanHalf, aspect, cameraWidth, cameraHeight;
  int width, height;  // of the G-buffers
};

/// Restir::temporalLanes' tests and inputs: the lanes in `valid` of cl's receivers reproject
/// into the previous image, pass[l] = 1 where the pixel pp they land in passes the similarity
/// test against prevKeys[pp]; then, if any passes, slot 0 of cl takes r[l] and slot 1 the
/// history prevFinal[pp] with M capped at cap x r[l].M, both in use where pass[l]; where
/// prevPoints is not null, slot 1's domain is prevPoints[pp].
bool temporalInputs(const Reprojection& cam, Similarity sim, float cap, const NeighbourKey* prevKeys,
                    const Reservoir* prevFinal, const SurfacePoint* prevPoints, uint32_t valid, const Reservoir* r,
                    CombineLanes& cl, uint32_t* pass);

/// Restir::gatherNeighbours: slots 1..k of cl take neighbour i of lane l (disc offsets of nb
/// times radius) from `current` with its similarity test against keys, in use only in the
/// lanes of mask `receives` (l < cl.lanes), in a width x height image; where points is not
/// null, each slot's domain is the neighbour's surface point.
bool neighbourInputs(const NeighbourKey* keys, const Reservoir* current, const SurfacePoint* points, int width,
                     int height, const NeighbourLanes& nb, uint32_t receives, int k, float radius, Similarity sim,
                     CombineLanes& cl);

// --- the influence-box source (bvh_kernel.cpp) ---

/// The ids[i] (i < n) whose boxes contain x, in order, to out (room for n); *count their
/// number. bounds: rows lo.x, lo.y, lo.z, hi.x, hi.y, hi.z of `stride` floats (a multiple of 16).
bool boxesContaining(const float* bounds, size_t stride, const uint32_t* ids, uint32_t n, const float* x, uint32_t* out,
                     uint32_t* count);

/// UniformIndex::sampleBlock (core/sampling.h): index[j] = min(floor(u[j] n), n - 1) (in
/// doubles) for the n = widths.size() indices and pmf[j] = widths.pmf(index[j]), by arithmetic
/// (ListIndex::wide, as drawFromList: no table to gather from).
bool uniformIndices(const ListIndex& widths, const float* u, int n, uint32_t* index, float* pmf);

/// UniformIndex::pmfBlock (core/sampling.h): pmf[j] = pWide where bit index[j] of wideBits is
/// set, else pNarrow (the indices below the map's count).
bool uniformPmfs(const uint32_t* wideBits, float pNarrow, float pWide, const uint32_t* index, int n, float* pmf);

/// AliasTable::sampleBlock (core/sampling.h): bins holds each bin's (keep, alias) words, count
/// bins; index[j] = bin i = floor(k count / 2^24) of u[j] = k / 2^24 where the rest of k count
/// (mod 2^24) is below its keep word, else its alias, and pmf[j] = pmf[index[j]].
bool aliasIndices(const uint32_t* bins, const float* pmfOf, uint32_t count, const float* u, int n, uint32_t* index,
                  float* pmf);

/// ListIndex draws from a list (core/sampling.h): emitter[j] = list[index.sample(u[j])] and
/// pmf[j] = index.pmf of that position, for j < n (the same values).
bool drawFromList(const uint32_t* list, const ListIndex& index, const float* u, int n, uint32_t* emitter, float* pmf);

/// Draws from a short list with a table of pmfs by emitter: for j < n, with
/// i = min(floor(u[j] k), k - 1) (in doubles, as ListIndex::sample), emitter[j] = i with k = all
/// for j < fromAll (uniform over all emitters, as UniformIndex), emitter[j] = list[i] with
/// k = count after them; pmf[j] = table[emitter[j]]. A list or table of at most kShortList
/// entries is looked up in registers instead of gathered: then its array must be readable (and
/// initialised) to kShortList entries.
constexpr uint32_t kShortList = 32;
bool shortList(const uint32_t* list, uint32_t count, int fromAll, uint32_t all, const float* table, uint32_t tableSize,
               const float* u, int n, uint32_t* emitter, float* pmf);

// --- the BSDF bound (bound_kernel.cpp) ---

/// BsdfBound's fields (estimators/bsdf_bound.h) of n emitters, each array readable to n
/// rounded up to 16: bounding spheres (cx, cy, cz, r), planes (normal nx, ny, nz through corner
/// px, py, pz), areas, and oneSided[e] != 0 where light leaves the front side only.
struct BoundEmitters {
  const float *cx, *cy, *cz, *r, *nx, *ny, *nz, *px, *py, *pz, *area;
  const uint32_t* oneSided;
  uint32_t n;
};

/// BsdfBound::mayCountScalar (*result) at point x with normal nrm (3 floats each), pmf[e] the
/// source's pmf of emitter e (readable to n rounded up to 16).
bool bsdfMayCount(const BoundEmitters& b, const float* x, const float* nrm, float lightSide, float bsdfSide,
                  const float* pmf, bool* result);

}  // namespace restir::simd
