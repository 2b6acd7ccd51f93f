#include "render/frame_loop.h"

#include <chrono>

#include "render/parallel.h"
#include "render/scene_motion.h"

namespace restir {

double msBetween(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

nlohmann::json StageTimes::toJson() const {
  return {{"primary", primary}, {"candidates", candidates}, {"temporal", temporal},
          {"spatial", spatial}, {"shading", shading},       {"update", update}};
}

void Film::add(std::vector<Vec3>& reflected, const std::vector<Vec3>* emitted) {
  const size_t n = reflected.size();
  // The first sample after clear() overwrites the sums (0 + v: the same bits as adding to 0).
  const bool first = count_ == 0;
  parallelFor(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i < r.end(); ++i) {
      const Vec3 s = emitted ? reflected[i] + (*emitted)[i] : reflected[i];
      for (int c = 0; c < 3; ++c) {
        double v = s[c];
        double& sum = sum_[3 * i + c];
        double& sumSq = sumSq_[3 * i + c];
        sum = (first ? 0.0 : sum) + v;
        sumSq = (first ? 0.0 : sumSq) + v * v;
      }
      reflected[i] = Vec3(0.0f);
    }
  });
  ++count_;
}

void Film::clear() { count_ = 0; }  // add() overwrites the sums next (no pass over them here)

Image Film::mean() const {
  Image img{width_, height_, std::vector<Vec3>(size_t(width_) * height_)};
  if (count_ == 0) return img;  // the sums may hold an earlier accumulation
  double inv = count_ ? 1.0 / double(count_) : 0.0;
  for (size_t i = 0; i < img.pixels.size(); ++i)
    img.pixels[i] = {float(sum_[3 * i] * inv), float(sum_[3 * i + 1] * inv), float(sum_[3 * i + 2] * inv)};
  return img;
}

Image Film::varianceOfMean() const {
  Image img{width_, height_, std::vector<Vec3>(size_t(width_) * height_)};
  if (count_ < 2) return img;
  double n = double(count_);
  for (size_t i = 0; i < img.pixels.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      double m = sum_[3 * i + c] / n;
      double var = std::max(0.0, (sumSq_[3 * i + c] - n * m * m) / (n - 1.0));
      img.pixels[i][c] = float(var / n);
    }
  return img;
}

FrameReport FrameLoop::step(const Camera& cam, Film& film, std::vector<Vec3>* frameImage) {
  const uint32_t f = frame_;
  const bool havePrevious = f > 0;
  auto t0 = std::chrono::steady_clock::now();
  StageTimes st;
  // Pose the scene at this frame's time.
  if (ctx_.motion) {
    StageTimer timer(st.update);
    if (ctx_.motion->pose(f)) {
      estimator_.sceneChanged(SceneChange{f, ctx_.motion->time(f), ctx_.motion->previous()});
      film.clear();
    }
  }
  if (frameImage) frameImage->assign(size_t(cam.width) * size_t(cam.height), Vec3(0.0f));
  for (uint32_t s = 0; s < spp_; ++s) {
    if (s == 0 && havePrevious) std::swap(current_, previous_);
    {
      StageTimer timer(st.primary);
      tracePrimary(ctx_.scene, ctx_.tracer, cam, ctx_.seed, f, s, ctx_.jitter, current_);
    }
    // The second G-buffer is allocated with the first, so that the first frame after one
    // warm-up frame does not spend its time faulting in new pages.
    if (f == 0 && s == 0) previous_.resize(current_.width, current_.height);
    // film.add leaves `out` zero for the next sample.
    if (out_.size() != current_.points.size()) out_.assign(current_.points.size(), Vec3(0.0f));
    FrameInput in{ctx_, f, s, current_, havePrevious ? &previous_ : nullptr};
    estimator_.render(in, out_, st);
    const std::vector<Vec3>* emitted = ctx_.reflectedOnly ? nullptr : &current_.emitted;
    if (frameImage)
      for (size_t i = 0; i < out_.size(); ++i)
        (*frameImage)[i] += (out_[i] + (emitted ? (*emitted)[i] : Vec3(0.0f))) * (1.0f / float(spp_));
    // Directly seen emitters show their radiance.
    film.add(out_, emitted);
  }
  ++frame_;
  return FrameReport{f, msBetween(t0, std::chrono::steady_clock::now()), st, film};
}

void runFrames(const RenderContext& ctx, Estimator& estimator, uint32_t frames, uint32_t spp,
               const std::function<Camera(uint32_t)>& cameraAt, Film& film,
               const std::function<bool(const FrameReport&)>& onFrame) {
  FrameLoop loop(ctx, estimator, spp);
  for (uint32_t f = 0; f < frames; ++f)
    if (!onFrame(loop.step(cameraAt(f), film))) break;
}

}  // namespace restir
