// `uniform` and `power`: one emitter sample per pixel sample with one shadow ray.
//   L = f_r L_e G V / p(y),   p(y) = P(e) / A_e   (area measure),
// P(e) = 1/N (uniform) or proportional to emitted power (alias table).
#include "core/rng.h"
#include "estimators/estimators.h"
#include "render/parallel.h"

namespace restir {

namespace {
class EmitterSampling final : public Estimator {
 public:
  EmitterSampling(const RenderContext& ctx, EmitterSelector::Kind kind)
      : set_(ctx.emitters), kind_(kind), selector_(ctx.emitters, kind) {}
  /// Powers change where emitters scale: the table is made anew.
  void sceneChanged(const SceneChange&) override { selector_ = EmitterSelector(set_, kind_); }

  void render(const FrameInput& in, std::vector<Vec3>& out, StageTimes& times) override {
    const EmitterSet& set = in.ctx.emitters;
    if (set.empty()) return;
    StageTimer timer(times.shading);
    const GBuffer& g = in.current;
    const FrameKey frameKey(in.ctx.seed, in.frame);
    forEachPixel(g.width, g.height, [&](int px, int py) {
      size_t pixel = size_t(py) * g.width + px;
      const SurfacePoint& sp = g.points[pixel];
      if (!sp.valid) return;
      Sampler rng(frameKey, pixel, streamSlot(in.sample, Stream::Light));
      uint32_t e = selector_.sample(rng.next());
      const Emitter& em = set.emitters[e];
      float u1 = rng.next(), u2 = rng.next();
      Vec3 y = em.point(sampleTriangleUniform(u1, u2));
      Vec3 f = unshadowedContribution(sp, em, y);
      if (maxComponent(f) <= 0) return;
      if (!in.ctx.tracer.visible(sp.x, sp.n, y, em.n)) return;
      float p = selector_.pmf(e) / em.area();
      out[pixel] = f / p;
    });
  }

 private:
  const EmitterSet& set_;
  EmitterSelector::Kind kind_;
  EmitterSelector selector_;
};
}  // namespace

std::unique_ptr<Estimator> makeEmitterSampling(const RenderContext& ctx, Params&, const std::string& selection) {
  return std::make_unique<EmitterSampling>(ctx, EmitterSelector::parse(selection));
}

}  // namespace restir
