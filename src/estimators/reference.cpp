// `reference`: one power-proportional emitter sample and one cosine-weighted BRDF sample per
// pixel sample, combined with the balance heuristic (Veach 1997). Unbiased; used as the
// ground truth the other methods are measured against.
//   light:  f_r L_e G V / p_A(y) * w_L,   w_L = p_L / (p_L + p_B)   (solid-angle pdfs)
//   BRDF:   albedo L_e(hit)       * w_B,   w_B = p_B / (p_L + p_B),  p_B = cos(theta) / pi
#include "core/rng.h"
#include "estimators/estimators.h"
#include "render/parallel.h"

namespace restir {

namespace {
class Reference final : public Estimator {
 public:
  explicit Reference(const RenderContext& ctx)
      : set_(ctx.emitters), selector_(ctx.emitters, EmitterSelector::Kind::Power) {}
  /// Powers change where emitters scale: the table is made anew.
  void sceneChanged(const SceneChange&) override { selector_ = EmitterSelector(set_, EmitterSelector::Kind::Power); }

  void render(const FrameInput& in, std::vector<Vec3>& out, StageTimes& times) override {
    const EmitterSet& set = in.ctx.emitters;
    if (set.empty()) return;
    StageTimer timer(times.shading);
    const GBuffer& g = in.current;
    const FrameKey frameKey(in.ctx.seed, in.frame);
    const RayTracer& tracer = in.ctx.tracer;
    forEachPixel(g.width, g.height, [&](int px, int py) {
      size_t pixel = size_t(py) * g.width + px;
      const SurfacePoint& sp = g.points[pixel];
      if (!sp.valid) return;
      Sampler rng(frameKey, pixel, streamSlot(in.sample, Stream::Light));
      Vec3 L(0.0f);
      // Emitter sample.
      {
        uint32_t e = selector_.sample(rng.next());
        const Emitter& em = set.emitters[e];
        float u1 = rng.next(), u2 = rng.next();
        Vec3 y = em.point(sampleTriangleUniform(u1, u2));
        Vec3 f = unshadowedContribution(sp, em, y);
        if (maxComponent(f) > 0 && tracer.visible(sp.x, sp.n, y, em.n)) {
          Vec3 d = y - sp.x;
          float dist2 = dot(d, d);
          Vec3 wi = d / std::sqrt(dist2);
          float pA = selector_.pmf(e) / em.area();
          float pL = pA * dist2 / std::fabs(dot(em.n, wi));
          float pB = cosineHemispherePdf(dot(sp.n, wi));
          L += f * (1.0f / pA) * (pL / (pL + pB));
        }
      }
      // BRDF sample.
      {
        float u1 = rng.next(), u2 = rng.next();
        Vec3 wi = Frame(sp.n).toWorld(sampleCosineHemisphere(u1, u2));
        float cosX = dot(sp.n, wi);
        if (cosX > 0) {
          Hit h = tracer.intersect(sp.x + sp.n * tracer.epsilon(), wi, 0.0f, kInf);
          int32_t e = h.valid() ? set.ofTriangle[h.prim] : -1;
          if (e >= 0) {
            const Emitter& em = set.emitters[size_t(e)];
            float cosY = -dot(em.n, wi);
            if (em.twoSided()) cosY = std::fabs(cosY);
            if (cosY > 0) {
              Vec3 y = sp.x + sp.n * tracer.epsilon() + wi * h.t;
              Vec3 d = y - sp.x;
              float dist2 = dot(d, d);
              float pL = selector_.pmf(uint32_t(e)) / em.area() * dist2 / cosY;
              float pB = cosineHemispherePdf(cosX);
              L += sp.albedo * em.Le * (pB / (pL + pB));
            }
          }
        }
      }
      out[pixel] = L;
    });
  }

 private:
  const EmitterSet& set_;
  EmitterSelector selector_;
};
}  // namespace

std::unique_ptr<Estimator> makeReference(const RenderContext& ctx, Params&) { return std::make_unique<Reference>(ctx); }

}  // namespace restir
