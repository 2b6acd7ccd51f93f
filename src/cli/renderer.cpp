#include "cli/renderer.h"

#include <cmath>

#include "core/error.h"

namespace restir {

namespace {
std::unique_ptr<Estimator> checkedEstimator(Session& session, const RenderContext& ctx, const std::string& method,
                                            int spp) {
  if (spp < 1 || spp > (1 << 20)) throw InputError("--spp " + std::to_string(spp) + ": expected 1 to 1048576");
  auto estimator = makeEstimator(method, ctx, session.params());
  session.checkParams();
  if (spp > estimator->maxSamplesPerFrame())
    throw InputError("--spp " + std::to_string(spp) + ": method " + method + " renders " +
                     std::to_string(estimator->maxSamplesPerFrame()) + " sample per pixel per frame; use --frames");
  session.checkMemory(kFrameBytesPerPixel);
  return estimator;
}
}  // namespace

Renderer::Renderer(const CommonOptions& common, const std::string& method, int spp,
                   const std::vector<std::string>& argv, std::shared_ptr<const LoadedScene> loaded)
    : session_(common, argv, std::move(loaded)),
      method_(method),
      spp_(spp),
      ctx_(session_.context()),
      estimator_(checkedEstimator(session_, ctx_, method, spp)),
      loop_(ctx_, *estimator_, uint32_t(spp)) {}

Film& Renderer::film() {
  if (!film_) film_ = std::make_unique<Film>(session_.width(), session_.height());
  return *film_;
}

FrameReport Renderer::step(Camera camera) {
  camera.width = session_.width();
  camera.height = session_.height();
  return loop_.step(camera, film(), keepFrame_ ? &frameImage_ : nullptr);
}

nlohmann::json Renderer::json() const {
  nlohmann::json j = session_.baseJson(method_);
  j["spp"] = spp_;
  j["frame_count"] = loop_.frames();
  const nlohmann::json stats = estimator_->stats();
  for (const auto& [k, v] : stats.items()) j[k] = v;
  return j;
}

double relativeStandardError(const Film& film) {
  Image m = film.mean(), v = film.varianceOfMean();
  double sm = 0, sv = 0;
  for (size_t i = 0; i < m.pixels.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      sm += m.pixels[i][c];
      sv += v.pixels[i][c];
    }
  return sm > 0 ? std::sqrt(sv / double(3 * m.pixels.size())) / (sm / double(3 * m.pixels.size())) : 0.0;
}

double renderReference(Session& session, const Camera& camera, const ReferenceRequest& request, Film& film,
                       const std::function<bool(uint64_t)>& onSample) {
  RenderContext ctx = session.context();
  auto estimator = makeReference(ctx, session.params());
  session.checkParams();
  session.checkMemory(kFrameBytesPerPixel);
  Camera cam = camera;
  cam.width = session.width();
  cam.height = session.height();
  // Each "frame" of the loop is one independent sample per pixel (static camera).
  runFrames(
      ctx, *estimator, request.maxSpp, 1, [&](uint32_t) { return cam; }, film,
      [&](const FrameReport& r) {
        const uint64_t n = r.frame + 1;
        if (!onSample(n)) return false;
        return !(request.relErr > 0 && n >= 2 && n % uint64_t(request.batch) == 0 &&
                 relativeStandardError(r.film) <= request.relErr);
      });
  return relativeStandardError(film);
}

}  // namespace restir
