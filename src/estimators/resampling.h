// Reservoirs and generalized resampled importance sampling (GRIS, Lin et al. 2022) in area
// measure on the emitters. A light sample y = (emitter, barycentrics) needs no Jacobian when it
// moves between pixels. Symbols follow the papers: pHat (target), W (unbiased contribution
// weight), M (confidence), wSum (sum of resampling weights).
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "accel/ray_tracer.h"
#include "core/counters.h"
#include "core/rng.h"
#include "lights/emitters.h"
#include "render/gbuffer.h"

namespace restir {

struct LightSample {
  uint32_t emitter = UINT32_MAX;
  Vec2 b;  // barycentrics of the emitter's vertices 1 and 2
  bool valid() const { return emitter != UINT32_MAX; }
};

/// A stored reservoir: the selected sample y, its contribution weight W and confidence M, and
/// pHat = pHat_x(y), y's target at the domain x the reservoir was made for (its pixel's surface
/// point, with that frame's emitters; 0 without a sample), the value W divides by: unbiased
/// weights read it as pHat_i(y_i) where they would evaluate it again (WeightContext::ownTarget).
struct Reservoir {
  LightSample y;
  float W = 0;
  float M = 0;
  float pHat = 0;
};

/// The target's score of an RGB contribution c: luminance(c), or |c| (TargetChannels). The
/// kernels' TargetOfFields and targetColumn do the same operations in the same order.
inline float targetScore(Vec3 c, TargetChannels t) {
  return t == TargetChannels::Norm ? std::sqrt((c.x * c.x + c.y * c.y) + c.z * c.z) : luminance(c);
}

/// Target function pHat_x(y) = score(f_r L_e G) at shading point sp, unshadowed: the luminance
/// of the contribution, or its norm (set.target).
inline float targetPdf(const SurfacePoint& sp, const EmitterSet& set, const LightSample& y) {
  if (!sp.valid || !y.valid()) return 0.0f;
  ++localCounters().targetEvals;
  const Emitter& e = set.emitters[y.emitter];
  return targetScore(unshadowedContribution(sp, e, e.point(y.b)), set.target);
}

/// p_B(y), the density in area measure of the point y = em.point(b) for a cosine-distributed
/// direction from sp (the BSDF candidates' technique): cos_x / pi |cos_y| / d^2 where cos_x > 0
/// and d^2 > 0, else 0; visibility left out (where it would matter, the integrand is zero).
inline float cosineLobeDensity(const SurfacePoint& sp, const Emitter& em, Vec2 b) {
  // As unshadowedContribution: the cosines scaled by |d|, divided by |d|^4.
  const Vec3 d = em.point(b) - sp.x;
  const float dist2 = dot(d, d);
  const float cosX = dot(sp.n, d), cosY = std::fabs(dot(em.n, d));
  const float invDist2 = 1.0f / dist2;
  return cosX > 0 && dist2 > 0 ? kInvPi * cosX * cosY * invDist2 * invDist2 : 0.0f;
}

/// Largest batch of targetPdfBatch.
constexpr int kTargetBatch = 64;

/// pHat_x(y_j) for n <= kTargetBatch light samples at one shading point, with the emitters'
/// areas (area[j], may be null). The same floating-point operations as targetPdf, run across
/// the samples in SIMD lanes (simd::targetPdfs), so every value equals targetPdf's bit for bit.
void targetPdfBatch(const SurfacePoint& sp, const EmitterSet& set, const LightSample* y, int n, float* pHat,
                    float* area = nullptr);
/// targetPdfBatch on samples in structure-of-arrays form: y_j = (emitter[j], (bx[j], by[j])); and
/// where pB is not null, cosineLobeDensity of each (the same bits; 0 where sp is not valid).
void targetPdfBatch(const SurfacePoint& sp, const EmitterSet& set, const uint32_t* emitter, const float* bx,
                    const float* by, int n, float* pHat, float* area = nullptr, float* pB = nullptr);

/// Weighted reservoir sampling over a stream (Chao 1982): keeps each candidate with
/// probability w / wSum using one uniform number per candidate.
struct StreamingReservoir {
  LightSample y;
  float wSum = 0;
  float pHatY = 0;  // target value of the kept sample at the receiving pixel
  bool update(const LightSample& candidate, float w, float pHat, float u) {
    if (!(w > 0)) return false;
    wSum += w;
    if (u * wSum < w) {
      y = candidate;
      pHatY = pHat;
      return true;
    }
    return false;
  }
  /// update() for candidates[0..n) in order, n <= kTargetBatch: the same sums and the same
  /// choice, with the running sums first and the keep tests free of branches.
  void updateBlock(const LightSample* candidates, const float* w, const float* pHat, const float* u, int n) {
    const int kept = updateWeights(w, pHat, u, n);
    if (kept >= 0) y = candidates[kept];
  }
  /// updateBlock without the samples: returns the index of the candidate kept from this block
  /// (-1: none), whose sample the caller then stores in y.
  int updateWeights(const float* w, const float* pHat, const float* u, int n) {
    float sums[kTargetBatch];
    float sum = wSum;
    for (int j = 0; j < n; ++j) {
      sum += w[j] > 0 ? w[j] : 0.0f;  // + 0 leaves the sum unchanged, as a skipped update does
      sums[j] = sum;
    }
    int kept = -1;
    for (int j = 0; j < n; ++j) kept = (w[j] > 0 && u[j] * sums[j] < w[j]) ? j : kept;
    wSum = sum;
    if (kept >= 0) pHatY = pHat[kept];
    return kept;
  }
  /// W = wSum / pHat(y) (0 when nothing was kept).
  float contributionWeight() const { return (y.valid() && pHatY > 0) ? wSum / pHatY : 0.0f; }
};

/// Pixels whose reservoirs run side by side (StreamingLanes, CombineLanes). In this code a
/// "lane" is always one of these kLanes pixels: lane l of a 4 x 4 block is its pixel l in row
/// order, and each structure-of-arrays field holds one value per lane.
constexpr int kLanes = 16;

/// kLanes weighted reservoirs side by side, one per lane (pixel), for candidate loops that
/// draw several pixels' candidates before they stream them: stream(w, u, n) runs candidates
/// j = 0 .. n-1 with weights w[j * kLanes + l] and uniform numbers u[j * kLanes + l] through
/// lane l as StreamingReservoir::update runs them through one reservoir, with the same running
/// sums in the same order and the same keep tests, so that each lane's wSum and choice equal
/// the reservoir's bit for bit. The lanes' serial sums run side by side instead of one after
/// another.
struct StreamingLanes {
  alignas(64) float wSum[kLanes];
  alignas(64) int32_t kept[kLanes];  // index of the candidate kept (-1: none)
  StreamingLanes() {
    for (int l = 0; l < kLanes; ++l) wSum[l] = 0.0f, kept[l] = -1;
  }
  void stream(const float* w, const float* u, int n) {
    if (simd::streamLanes(w, u, n, wSum, kept)) return;
    for (int j = 0; j < n; ++j) {
      const float* wj = w + size_t(j) * kLanes;
      const float* uj = u + size_t(j) * kLanes;
      for (int l = 0; l < kLanes; ++l) {
        const float sum = wSum[l] + (wj[l] > 0 ? wj[l] : 0.0f);  // + 0: as a skipped update
        wSum[l] = sum;
        kept[l] = ((wj[l] > 0) & (uj[l] * sum < wj[l])) ? j : kept[l];
      }
    }
  }
};

/// One reservoir offered to a combination, with the domain (pixel) it came from.
struct ReuseInput {
  const Reservoir* r;
  const SurfacePoint* sp;  // the domain's shading point (for pHat_j, visibility and support)
  /// The domain's emitters where they are not the combination's: the previous frame's, for a
  /// history from before the emitters moved (null: the combination's).
  const EmitterSet* set = nullptr;
};

/// pHat_j of a domain whose emitters were `domainSet`, for sample y of the combination's
/// emitters `set`, in the combination's area measure: the sample (emitter, barycentrics) is at
/// its emitter's old place there, and the shift between the two frames' emitters has the
/// Jacobian A_old / A_new (area measure on the emitter).
inline float shiftedTarget(const SurfacePoint& sp, const EmitterSet& domainSet, const EmitterSet& set,
                           const LightSample& y) {
  const float p = targetPdf(sp, domainSet, y);
  return p > 0 ? p * (domainSet.emitters[y.emitter].area() / set.emitters[y.emitter].area()) : p;
}

/// Where the domains' candidate pdfs are positive: unbiased weights take pHat_j(y) = 0 outside
/// domain j's support. Restir<Source> answers from its source's pmf (SourceSupport, restir.h),
/// so this code knows nothing of a source's shape.
class SupportTest {
 public:
  virtual ~SupportTest() = default;
  /// Every domain reaches every emitter (the test is skipped).
  virtual bool full() const = 0;
  /// reached[a]: can the candidates of the domain at surface point xj (valid) produce the
  /// sample y[a] (its candidate density is positive there)? For a < n.
  virtual void reaches(const SurfacePoint& xj, const LightSample* y, int n, bool* reached) const = 0;
  /// reaches() for one sample.
  virtual bool reachesOne(const SurfacePoint& xj, const LightSample& y) const {
    bool r;
    reaches(xj, &y, 1, &r);
    return r;
  }
};

/// The SupportTest of full-support sources.
struct FullSupport final : SupportTest {
  bool full() const override { return true; }
  void reaches(const SurfacePoint&, const LightSample*, int n, bool* reached) const override {
    for (int a = 0; a < n; ++a) reached[a] = true;
  }
};

struct ReuseWeight;  // reuse_weights.h
/// The default weight (`reuse.weights=biased`).
const ReuseWeight* defaultReuseWeight();

struct CombineOptions {
  const ReuseWeight* weights = defaultReuseWeight();  // `reuse.weights`
  bool visibility = false;                            // unbiased weights: pHat_j includes V(x_j, y)
};

/// Combines inputs[0..n) (inputs[0] is the canonical reservoir of the receiving pixel q) into
/// one reservoir for q:  w_i = m_i(y_i) pHat_q(y_i) W_i,  W = sum w_i / pHat_q(y),  M = sum M_i.
/// pHat_q is evaluated at q, never taken from storage.
Reservoir combineReservoirs(const SurfacePoint& q, const ReuseInput* inputs, int n, const EmitterSet& set,
                            const RayTracer& tracer, const SupportTest& support, const CombineOptions& opt,
                            Sampler& rng);

/// The receivers and inputs of up to kLanes biased combinations in structure-of-arrays form.
/// Lane l is one receiving pixel q_l; its inputs are the slots i = 0, 1, ... with use[i][l]
/// set, in slot order (slot 0 its canonical reservoir). The combination's uniform numbers come
/// from the lane's stream: input c (counting used slots) takes dimension dim[l] + c of key[l],
/// as `combineReservoirs` takes one `next()` per input.
struct CombineLanes {
  static constexpr int kSlots = 65;  // reuse.k <= 64, plus the canonical input
  struct Slot {
    alignas(64) uint32_t emitter[kLanes];
    alignas(64) float bx[kLanes];
    alignas(64) float by[kLanes];
    alignas(64) float W[kLanes];
    alignas(64) float M[kLanes];
    alignas(64) uint32_t use[kLanes];  // 0 or 1
    // The surface point of the domain the reservoir came from (slots > 0, where `domains`):
    // unbiased weights evaluate the candidates there; and the reservoir's pHat (its sample's
    // target there).
    alignas(64) float x[3][kLanes], n[3][kLanes], albedo[3][kLanes];
    alignas(64) float pHat[kLanes];
  };
  int lanes = 0;         // lanes (pixels) in use: 0..lanes-1
  int slots = 0;         // slots filled for every lane in use
  bool domains = false;  // slots > 0 carry their domains' surface points (slot 0's is the receiver)
  alignas(64) float x[3][kLanes], n[3][kLanes], albedo[3][kLanes];
  alignas(64) uint64_t key[kLanes];
  alignas(64) uint32_t dim[kLanes];
  Slot slot[kSlots];

  /// Lane l receives at q (its stream set apart, by setStreams or as below).
  void setReceiver(int l, const SurfacePoint& q) {
    for (int c = 0; c < 3; ++c) x[c][l] = q.x[c], n[c][l] = q.n[c], albedo[c][l] = q.albedo[c];
  }
  /// Lane l receives at q and draws from rng's stream where rng stands now.
  void setReceiver(int l, const SurfacePoint& q, const Sampler& rng) {
    setReceiver(l, q);
    key[l] = rng.key(), dim[l] = rng.dimension();
  }
  /// Every lane l draws from the start of the stream of (f, pixel[l], sample), as a fresh
  /// Sampler(f, pixel[l], sample) would (the keys in SIMD lanes, simd::laneKeys).
  void setStreams(FrameKey f, const size_t* pixel, uint32_t sample) {
    if (!simd::laneKeys(f.key, pixel, sample, key))
      for (int l = 0; l < kLanes; ++l) key[l] = Sampler::keyOf(f, pixel[l], sample);
    for (int l = 0; l < kLanes; ++l) dim[l] = 0;
  }
  /// Slot i of lane l holds reservoir r, an input of the lane's combination when `use`, from
  /// the domain at surface point `domain` (kept where `domains` is set).
  void setInput(int i, int l, const Reservoir& r, bool use, const SurfacePoint& domain) {
    Slot& s = slot[i];
    s.emitter[l] = r.y.emitter, s.bx[l] = r.y.b.x, s.by[l] = r.y.b.y, s.W[l] = r.W, s.M[l] = r.M;
    s.use[l] = uint32_t(use);
    if (domains) {
      for (int c = 0; c < 3; ++c) s.x[c][l] = domain.x[c], s.n[c][l] = domain.n[c], s.albedo[c][l] = domain.albedo[c];
      s.pHat[l] = r.pHat;
    }
  }
};

/// The spatial neighbours of the pixels in a CombineLanes' lanes: pixel (px, py) of lane l, its
/// depth, and its k points in the unit disc (discOffset(), restir.h, makes them whole-pixel offsets).
struct NeighbourLanes {
  alignas(64) int32_t px[kLanes], py[kLanes];
  alignas(64) float depth[kLanes];
  alignas(64) float dx[64][kLanes], dy[64][kLanes];
};

/// Is x visible from emitter point y of sample s?
inline bool sampleVisible(const RayTracer& tracer, const SurfacePoint& sp, const EmitterSet& set,
                          const LightSample& s) {
  const Emitter& e = set.emitters[s.emitter];
  return tracer.visible(sp.x, sp.n, e.point(s.b), e.n);
}

}  // namespace restir
