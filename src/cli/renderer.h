// One method on one scene, stepped a frame at a time: a Session, the method's estimator, the
// frame loop and the film. `restir render` steps it through the scene's cameras; the Python API
// (python/restirlab) and the live viewer through any camera the caller sets. One code path.
#pragma once
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/session.h"
#include "estimators/estimators.h"
#include "render/frame_loop.h"

namespace restir {

/// Memory a frame loop holds per pixel, about: two G-buffers (points, keys, emitted radiance),
/// the frame's estimate, the film's sums, and 60 bytes for an estimator's buffers (ReSTIR's
/// three reservoir buffers).
constexpr size_t kFrameBytesPerPixel =
    2 * (sizeof(SurfacePoint) + sizeof(NeighbourKey) + sizeof(Vec3)) + sizeof(Vec3) + 6 * sizeof(double) + 60;

class Renderer {
 public:
  /// Makes the session (loading the scene, or copying `loaded`), the estimator of `method` with
  /// the method keys of common.sets, and checks every key, `spp` and the memory the run needs.
  /// Throws InputError on bad input. Nothing is rendered or allocated for the film yet.
  Renderer(const CommonOptions& common, const std::string& method, int spp, const std::vector<std::string>& argv,
           std::shared_ptr<const LoadedScene> loaded = nullptr);

  /// Renders the next frame through the scene's camera of that frame (its path, or orbit).
  FrameReport step() { return step(session_.cameraAt(loop_.frames())); }
  /// Renders the next frame through `camera` (at the session's resolution whatever camera says).
  FrameReport step(Camera camera);
  /// The accumulation starts over with the next frame; the estimator keeps its history.
  void restartAccumulation() { film().clear(); }
  /// With it on, frameImage() holds the last frame's own image (the mean of its samples).
  void keepFrameImage(bool on) { keepFrame_ = on; }
  const std::vector<Vec3>& frameImage() const { return frameImage_; }
  /// The accumulation so far (allocated with the first frame).
  Film& film();
  uint32_t frames() const { return loop_.frames(); }
  Session& session() { return session_; }
  const std::string& method() const { return method_; }
  int spp() const { return spp_; }
  /// The run JSON of what has been rendered: the session's part, spp, frame_count, and the
  /// method's figures.
  nlohmann::json json() const;

 private:
  Session session_;
  std::string method_;
  int spp_;
  RenderContext ctx_;
  std::unique_ptr<Estimator> estimator_;
  FrameLoop loop_;
  std::unique_ptr<Film> film_;
  bool keepFrame_ = false;
  std::vector<Vec3> frameImage_;
};

/// The unbiased MIS reference of the session's pose (Session::holdFrame first for an animated
/// scene) through `camera`: independent samples per pixel into `film` until `maxSpp`, or until
/// the relative standard error is at most `relErr` (checked every `batch` samples; 0: never), or
/// until onSample(samples so far) returns false. Checks the keys and the memory (InputError).
/// Returns the final relative standard error.
struct ReferenceRequest {
  uint32_t maxSpp = 1024;
  double relErr = 0;
  int batch = 16;
};
double renderReference(Session& session, const Camera& camera, const ReferenceRequest& request, Film& film,
                       const std::function<bool(uint64_t)>& onSample);

/// Relative standard error of an accumulated image: sqrt(mean variance of the mean) / mean value.
double relativeStandardError(const Film& film);

}  // namespace restir
