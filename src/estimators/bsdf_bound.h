// The bound that lets a pixel skip its BSDF candidates' rays where none could count
// (Restir::bsdfMayCount, `candidates.bsdf_bound`): for each emitter, its bounding sphere and its
// plane, field by field, and the test over all of them at a point, in the SIMD kernel
// (simd::bsdfMayCount) or in scalar code, which give the same answer.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/math.h"
#include "lights/emitters.h"
#include "simd/kernels.h"

namespace restir {

/// Can a BSDF candidate at x pass the cutoff, s_B(y) > tau for some point y of some emitter e?
/// s_B > tau iff tau M p_L(y) < (1 - tau) N p_B(y), with p_L = pmf_e / A_e and
/// p_B(y) = cos_x |cos_y| / (pi d^2). Over the points of e: d >= d_min, the larger of the
/// distances to e's bounding sphere and to its plane (h); d cos_y = h, and d cos_x <= h_x, how far
/// e's sphere rises above x's tangent plane; so pi p_B <= min(1, h_x / d_min) min(1, h / d_min) /
/// d_min^2. None can where all of e lies below x's horizon or x lies behind a one-sided e (pHat
/// = 0 there, which Restir's sharedWeights rays and bsdfHit require).
/// Margins (`slack`) keep the bound above the floats' rounding.
/// With lightSide = tau M pi and bsdfSide = (1 - tau) N (times a margin), e may count where
///   lightSide pmf_e d_min^4 < bsdfSide A_e min(d_min, h_x) min(d_min, h).
class BsdfBound {
 public:
  /// At most this many emitters (a scan per point); more: empty(), and mayCount is never asked.
  static constexpr uint32_t kMaxEmitters = 64;

  /// The fields of `set`'s emitters, or none where it has more than kMaxEmitters.
  void build(const EmitterSet& set) {
    n_ = set.size() <= kMaxEmitters ? uint32_t(set.size()) : 0u;
    const size_t padded = (size_t(n_) + 15) / 16 * 16;  // the kernel reads whole vectors
    for (std::vector<float>* f : {&cx_, &cy_, &cz_, &r_, &nx_, &ny_, &nz_, &px_, &py_, &pz_, &area_})
      f->assign(padded, 0.0f);
    oneSided_.assign(padded, 0u);
    for (uint32_t e = 0; e < n_; ++e) {
      const Emitter& em = set.emitters[e];
      const Vec3 c = em.centroid();
      cx_[e] = c.x, cy_[e] = c.y, cz_[e] = c.z, r_[e] = em.boundingRadius();
      nx_[e] = em.n.x, ny_[e] = em.n.y, nz_[e] = em.n.z, px_[e] = em.p0.x, py_[e] = em.p0.y, pz_[e] = em.p0.z;
      area_[e] = em.area(), oneSided_[e] = em.twoSided() ? 0u : 1u;
    }
  }
  bool empty() const { return n_ == 0; }
  uint32_t size() const { return n_; }

  /// The test at point x with normal n, pmf[e] the source's pmf of emitter e (e < size(); the
  /// array readable to size() rounded up to 16): the SIMD kernel where it runs, else
  /// mayCountScalar.
  bool mayCount(Vec3 x, Vec3 n, float lightSide, float bsdfSide, const float* pmf) const {
    const float xs[3] = {x.x, x.y, x.z}, ns[3] = {n.x, n.y, n.z};
    bool result;
    if (simd::bsdfMayCount(fields(), xs, ns, lightSide, bsdfSide, pmf, &result)) return result;
    return mayCountScalar(x, n, lightSide, bsdfSide, [&](uint32_t e) { return pmf[e]; });
  }
  /// The same in scalar code, emitter by emitter, pmfOf(e) asked only for the emitters past the
  /// geometric culls, stopping at the first that may count.
  template <class PmfOf>
  bool mayCountScalar(Vec3 x, Vec3 n, float lightSide, float bsdfSide, const PmfOf& pmfOf) const {
    for (uint32_t e = 0; e < n_; ++e) {
      const Vec3 d = Vec3(cx_[e], cy_[e], cz_[e]) - x;
      const float dist = length(d), r = r_[e], slack = 1e-4f * (dist + r);
      const float hx = dot(n, d) + r + slack,
                  plane = dot(Vec3(nx_[e], ny_[e], nz_[e]), x - Vec3(px_[e], py_[e], pz_[e]));
      if (hx <= 0) continue;                         // below the horizon
      if (oneSided_[e] && plane < -slack) continue;  // behind a one-sided emitter
      const float h = std::fabs(plane) + slack, dMin = std::max(std::max(0.0f, dist - r - slack), h);
      const float d2 = dMin * dMin;
      if (lightSide * pmfOf(e) * d2 * d2 < bsdfSide * area_[e] * std::min(dMin, hx) * std::min(dMin, h)) return true;
    }
    return false;
  }

 private:
  simd::BoundEmitters fields() const {
    return {cx_.data(), cy_.data(), cz_.data(), r_.data(),    nx_.data(),       ny_.data(), nz_.data(),
            px_.data(), py_.data(), pz_.data(), area_.data(), oneSided_.data(), n_};
  }
  uint32_t n_ = 0;
  // Bounding sphere (centroid, radius), plane (normal, corner p0), area: emitter e at [e].
  std::vector<float> cx_, cy_, cz_, r_, nx_, ny_, nz_, px_, py_, pz_, area_;
  std::vector<uint32_t> oneSided_;  // 1: light leaves the front side only
};

}  // namespace restir
