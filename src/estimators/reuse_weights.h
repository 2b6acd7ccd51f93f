// Reuse (MIS) weights m_i of a reservoir combination (combineReservoirs), one file each, and
// their registry: `reuse.weights=NAME` (docs/extending.md: a new weight is one file and one
// line in reuse_weights.cpp).
#pragma once
#include <string>
#include <vector>

#include "estimators/resampling.h"

namespace restir {

/// One combination as its weights see it: the domains inputs[0..n) (inputs[0] the receiver's
/// canonical reservoir) and the candidates y[0..c), candidate a from input idx[a], with
/// Msum = sum_j M_j over every input. Built by combineReservoirs.
class WeightContext {
 public:
  static constexpr int kMaxInputs = 65;  // reuse.k <= 64, plus the canonical input
  WeightContext(const ReuseInput* inputs, int n, const LightSample* y, const int* idx, int c, float Msum,
                const EmitterSet& set, const RayTracer& tracer, const SupportTest& support, bool visibility)
      : inputs(inputs),
        n(n),
        y(y),
        idx(idx),
        c(c),
        Msum(Msum),
        set_(set),
        tracer_(tracer),
        support_(support),
        full_(support.full()),
        visibility_(visibility) {}

  const ReuseInput* inputs;
  int n;
  const LightSample* y;
  const int* idx;
  int c;
  float Msum;

  /// pHat_j(y_a) as unbiased weights need it: 0 where domain j has no surface or M_j <= 0, or
  /// where its candidate pdf cannot produce y_a (SupportTest); times V(x_j, y_a) with
  /// `reuse.visibility`.
  /// The support is asked only where the target is not zero (a support test may cost a
  /// preparation of the domain or a ray; the value is zero either way).
  float target(int j, int a) const {
    const ReuseInput& in = inputs[j];
    if (!in.sp->valid || in.r->M <= 0) return 0.0f;
    const float p = in.set ? shiftedTarget(*in.sp, *in.set, set_, y[a]) : targetPdf(*in.sp, set_, y[a]);
    if (p == 0.0f || !inSupport(j, a)) return 0.0f;
    if (p > 0 && visibility_ && !sampleVisible(tracer_, *in.sp, set_, y[a])) return 0.0f;
    return p;
  }
  /// target(j, a) for every candidate a < c into p[a]: the same values, evaluated in batches.
  void targets(int j, float* p) const;
  /// target(i, a) for candidate a from input i itself, pHat_i(y_i): the input's stored pHat
  /// (Reservoir::pHat) where that is the value, with full support, no visibility test and the
  /// combination's emitters; else evaluated.
  float ownTarget(int i, int a) const {
    const ReuseInput& in = inputs[i];
    if (!full_ || visibility_ || in.set) return target(i, a);
    return in.sp->valid && in.r->M > 0 ? in.r->pHat : 0.0f;
  }

 private:
  /// Whether domain j's support holds candidate a (asked of the SupportTest once per pair).
  /// targets() asks a row's candidates of non-zero target together, target() one at a time
  /// (pairwise weights call it for O(n) of the n^2 pairs).
  bool inSupport(int j, int a) const {
    if (full_) return true;
    if (!rowReady_[j]) known_[j][0] = known_[j][1] = 0, rowReady_[j] = true;
    const uint64_t bit = 1ull << (a & 63);
    if (!(known_[j][a >> 6] & bit)) {
      reached_[j][a] = support_.reachesOne(*inputs[j].sp, y[a]);
      known_[j][a >> 6] |= bit;
    }
    return reached_[j][a];
  }
  /// The support of domain j for the candidates whose target q is not zero, all at once.
  void fillSupportRow(int j, const float* q) const;
  const EmitterSet& set_;
  const RayTracer& tracer_;
  const SupportTest& support_;
  bool full_, visibility_;
  mutable bool rowReady_[kMaxInputs] = {};  // known_[j] is set up
  mutable uint64_t known_[kMaxInputs][2];   // which of row j's answers are in reached_
  mutable bool reached_[kMaxInputs][kMaxInputs];
};

/// The combinations of the lanes of a CombineLanes as their weights see them (combineLanes):
/// lane l combines the slots i < in.slots with use[l] set, slot 0 its canonical input at the
/// receiver, the others from the domains in their slots. Lane by lane the same values as the
/// WeightContext of the lane's combineReservoirs (full support, no visibility).
struct LaneWeightContext {
  const CombineLanes& in;
  const EmitterSet& set;
  const float* Msum;                 // [l]: sum of M_i over lane l's inputs
  const float* count;                // [l]: lane l's number of inputs, n
  const float (*pHatQ)[kLanes];      // [i][l]: pHat at the receiver of slot i's sample (0: none)
  const uint32_t (*sample)[kLanes];  // [i][l]: 1 where slot i's sample counts (a candidate or not)
  /// out[l] = pHat_j(y_i) as WeightContext::target gives it: slot j's domain, slot i's sample; 0
  /// where slot j is not in use or M_j <= 0, or where slot i has no sample. For j = 0, the
  /// receiver's own domain, it is pHatQ (evaluated once, in combineLanes).
  void target(int j, int i, float* out) const;
  /// target(i, i, out), slot i's sample at its own domain: the reservoirs' stored pHat
  /// (Reservoir::pHat, Slot::pHat; pHatQ for slot 0), not evaluated again.
  void ownTarget(int i, float* out) const;
};

struct ReuseWeight {
  std::string name;     // the value of `reuse.weights`
  std::string summary;  // one line, for docs
  /// m[a], the weight of candidate a < ctx.c for the input it came from.
  void (*weights)(const WeightContext& ctx, float* m);
  /// m[i][l], the weight of slot i's sample in lane l, the same as `weights` gives the lane's
  /// combination: where it is set, ReSTIR runs the combinations 16 pixels side by side
  /// (combineLanes). Null: pixel by pixel only.
  void (*lanes)(const LaneWeightContext& ctx, float (*m)[kLanes]) = nullptr;
  /// The weight reads the domains' targets (unbiased weights): lanes then need the domains'
  /// surface points (CombineLanes::domains), full support and no visibility test.
  bool needsDomains = false;
};

/// combineReservoirs for the lanes of `in` with weight w (w.lanes set), out[l] for lane l: the
/// same floating-point operations in the same order for every pixel, run across the pixels
/// side by side, so each result equals combineReservoirs' bit for bit.
void combineLanes(const CombineLanes& in, const EmitterSet& set, const ReuseWeight& w, Reservoir* out);

/// Every registered weight; the first one is the default.
const std::vector<ReuseWeight>& reuseWeights();
/// The weight named `name`; InputError naming the choices for an unknown one.
const ReuseWeight& reuseWeight(const std::string& name);

}  // namespace restir
