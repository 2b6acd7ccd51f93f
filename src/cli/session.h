// What every `restir` subcommand shares: loading the scene with its `scene.*` keys, the
// camera (resolution override, orbit), the tracer and emitters, timings, and the run JSON.
#pragma once
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "accel/ray_tracer.h"
#include "core/params.h"
#include "lights/emitters.h"
#include "render/frame_loop.h"
#include "render/scene_motion.h"
#include "scene/scene.h"

namespace restir {

struct CommonOptions {
  std::string scene;
  int width = -1, height = -1;  // -1: the scene camera's
  uint64_t seed = 1;
  int threads = 0;  // 0: all
  std::vector<std::string> sets;
  std::string out;  // OUT.exr
  float exposure = 0;
  bool quiet = false;
  bool dryRun = false;       // --dry-run: check everything, run and write nothing
  double fps = 30;           // --fps: animated scenes, frame f at time scene.time + f / fps
  std::string aov = "full";  // --aov: full (reflected + directly seen emission) or reflected
};

/// A scene loaded once with its scene.* keys (the Python API's Scene): sessions made from it
/// copy it instead of loading it again.
struct LoadedScene {
  Scene scene;
  Params keys;  // the scene.* keys, without the prefix, as the loader read them
  double loadMs = 0;
};
/// Loads `scene` (a built-in name, a file, or JSON text) with `--set`-style scene.* entries.
/// Throws InputError on bad input or on a key the scene did not read.
std::shared_ptr<const LoadedScene> loadSceneOnce(const std::string& scene, const std::vector<std::string>& sets);

class Session {
 public:
  /// Loads and validates the scene (or, with `loaded`, copies it: opt.sets then holds method
  /// keys only) and builds the tracer. Throws InputError on bad input.
  explicit Session(const CommonOptions& opt, const std::vector<std::string>& argv,
                   std::shared_ptr<const LoadedScene> loaded = nullptr);

  const Scene& scene() const { return scene_; }
  const RayTracer& tracer() const { return *tracer_; }
  const EmitterSet& emitters() const { return emitters_; }
  RenderContext context() const {
    return RenderContext{
        scene_, *tracer_, emitters_, opt_.seed, jitter_, held_ ? nullptr : motion_.get(), opt_.aov == "reflected"};
  }
  /// The scene's motion (null for a static scene).
  const SceneMotion* motion() const { return motion_.get(); }
  /// An animated scene posed at frame f's time and held there: context() then has no motion.
  void holdFrame(uint32_t f);
  /// Method keys (everything but scene.*).
  Params& params() { return params_; }
  /// Camera of frame f: the scene's path or orbit, at the requested resolution.
  Camera cameraAt(uint32_t f) const;
  int width() const { return base_.width; }
  int height() const { return base_.height; }
  /// Throws InputError for any `--set` key nothing read.
  void checkParams() const;
  /// The run JSON's common part (scene, params, seed, size, counts, timings so far).
  nlohmann::json baseJson(const std::string& method) const;
  /// OUT without its .exr extension.
  std::string stem() const { return stem_; }
  const CommonOptions& options() const { return opt_; }
  double loadMs() const { return loadMs_; }
  double buildMs() const { return buildMs_; }
  /// Refuses (InputError) a run whose buffers would not fit in memory, naming the bytes.
  void checkMemory(size_t bytesPerPixel, size_t extraBytes = 0) const;

 private:
  CommonOptions opt_;
  std::vector<std::string> argv_;
  Params sceneParams_, params_;
  Scene scene_;
  EmitterSet emitters_;
  std::unique_ptr<RayTracer> tracer_;
  std::unique_ptr<SceneMotion> motion_;  // animated scenes
  bool held_ = false;
  Camera base_;
  double orbitDeg_ = 0;
  bool jitter_ = true;
  double loadMs_ = 0, buildMs_ = 0;
  std::string stem_;
};

/// Writes OUT.exr and OUT.png (preview) for an image.
void writeImages(const std::string& stem, const Image& img, float exposure);

/// A run's outputs: STEM.exr and STEM.png of `img`, and STEM.json of `j` with its `nan_count`
/// (the non-finite pixels of img, which it returns). `restir render`, `restir reference` and
/// the Python API's save all write them so.
size_t writeRun(const std::string& stem, const Image& img, float exposure, nlohmann::json j);

/// Counts non-finite values in an image.
size_t countNonFinite(const Image& img);

/// The end of a --dry-run: prints what the command would do (to stdout) and returns 0.
int dryRunDone(const Session& session, const std::string& what);

/// Prints a one-line progress bar to stderr (only when stderr is a terminal, unless forced).
void progress(const std::string& what, uint64_t done, uint64_t total, bool quiet);

}  // namespace restir
