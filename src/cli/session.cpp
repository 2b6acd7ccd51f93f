#include "cli/session.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "simd/targets.h"

#ifndef RESTIR_VERSION
#define RESTIR_VERSION "dev"
#endif

namespace restir {

namespace {
double msSinceStart(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
std::string hex(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", (unsigned long long)v);
  return buf;
}
/// Splits `--set` entries into scene.* keys (prefix removed) and method keys.
void splitSets(const std::vector<std::string>& sets, Params& scene, Params& method) {
  for (const std::string& s : sets) {
    Params tmp;
    tmp.setFromString(s);
    auto eq = s.find('=');
    std::string key = s.substr(0, eq), value = s.substr(eq + 1);
    const bool isScene = key.rfind("scene.", 0) == 0;
    Params& into = isScene ? scene : method;
    const std::string name = isScene ? key.substr(6) : key;
    if (into.has(name)) throw InputError("--set key '" + key + "' given twice");
    into.set(name, value);
  }
}
/// `scene.time`, the time of frame 0: read where it means something (an animated scene, or given),
/// so that a key nothing reads stays an error.
double sceneTime(const Scene& scene, Params& sceneParams) {
  return scene.animated() || sceneParams.has("time") ? sceneParams.getFloat("time", 0.0, -1e9, 1e9) : 0;
}
}  // namespace

std::shared_ptr<const LoadedScene> loadSceneOnce(const std::string& scene, const std::vector<std::string>& sets) {
  auto loaded = std::make_shared<LoadedScene>();
  for (const std::string& s : sets)
    if (s.rfind("scene.", 0) != 0)
      throw InputError("key '" + s.substr(0, s.find('=')) + "': a scene takes scene.* keys only");
  Params method;
  splitSets(sets, loaded->keys, method);
  auto t0 = std::chrono::steady_clock::now();
  loaded->scene = loadScene(scene, loaded->keys);
  sceneTime(loaded->scene, loaded->keys);  // read by each Session made from it
  loaded->keys.checkAllUsed();
  loaded->loadMs = msSinceStart(t0);
  return loaded;
}

Session::Session(const CommonOptions& opt, const std::vector<std::string>& argv,
                 std::shared_ptr<const LoadedScene> loaded)
    : opt_(opt), argv_(argv) {
  // Output path first: a bad --out must fail before any work.
  if (!opt.out.empty()) {
    std::filesystem::path p(opt.out);
    if (p.extension() != ".exr") throw InputError("--out " + opt.out + ": expected a path ending in .exr");
    std::filesystem::path dir = p.parent_path().empty() ? std::filesystem::path(".") : p.parent_path();
    if (!std::filesystem::is_directory(dir))
      throw InputError("--out " + opt.out + ": directory " + dir.string() + " does not exist");
    stem_ = (p.parent_path() / p.stem()).string();
  }
  splitSets(opt.sets, sceneParams_, params_);
  if (opt.aov != "full" && opt.aov != "reflected")
    throw InputError("--aov " + opt.aov + ": expected full or reflected");
  auto t0 = std::chrono::steady_clock::now();
  if (loaded) {
    for (const std::string& s : opt.sets)
      if (s.rfind("scene.", 0) == 0)
        throw InputError("key '" + s.substr(0, s.find('=')) + "': scene keys belong to the loaded scene");
    scene_ = loaded->scene;
    sceneParams_ = loaded->keys;
  } else {
    scene_ = loadScene(opt.scene, sceneParams_);
  }
  emitters_ = EmitterSet(scene_);
  // target.channels: how the resampling methods' target scores a contribution (the only
  // key of the emitters: `power`, `uniform` and the reference have no target).
  emitters_.target = targetChannels(params_);
  loadMs_ = (loaded ? loaded->loadMs : 0.0) + msSinceStart(t0);
  tracer_ = std::make_unique<RayTracer>(scene_);
  buildMs_ = tracer_->buildMs();
  // scene.time: the time of frame 0 (read where it means something: a key nothing reads is an error).
  const double time0 = sceneTime(scene_, sceneParams_);
  if (!(opt.fps > 0 && opt.fps <= 1e6))
    throw InputError("--fps " + std::to_string(opt.fps) + ": expected 0 < fps <= 1e6");
  if (scene_.animated()) motion_ = std::make_unique<SceneMotion>(scene_, *tracer_, emitters_, opt.fps, time0);

  base_ = scene_.camera;
  if (opt.width != -1) base_.width = opt.width;
  if (opt.height != -1) base_.height = opt.height;
  if (base_.width < 1 || base_.width > 16384 || base_.height < 1 || base_.height > 16384)
    throw InputError("resolution " + std::to_string(base_.width) + "x" + std::to_string(base_.height) +
                     " out of range (1 to 16384 per side)");
  orbitDeg_ = params_.getFloat("camera.orbit", 0.0, -360.0, 360.0);
  jitter_ = params_.getBool("film.jitter", true);
}

Camera Session::cameraAt(uint32_t f) const {
  Camera c = base_;
  if (!scene_.cameraPath.empty()) {
    c = scene_.cameraPath[std::min<size_t>(f, scene_.cameraPath.size() - 1)];
    c.width = base_.width;
    c.height = base_.height;
  }
  if (orbitDeg_ != 0) {
    Affine r = Affine::rotate(c.up, float(orbitDeg_ * f));
    c.position = c.target + r.vector(c.position - c.target);
  }
  return c;
}

void Session::holdFrame(uint32_t f) {
  if (motion_) motion_->pose(f);
  held_ = true;
}

void Session::checkParams() const {
  sceneParams_.checkAllUsed();
  params_.checkAllUsed();
}

void Session::checkMemory(size_t bytesPerPixel, size_t extra) const {
  size_t pixels = size_t(base_.width) * size_t(base_.height);
  size_t need = pixels * bytesPerPixel + extra;
  long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGE_SIZE);
  size_t have = (pages > 0 && pageSize > 0) ? size_t(pages) * size_t(pageSize) : size_t(8) << 30;
  if (need > have / 10 * 8)
    throw InputError("this run would need about " + std::to_string(need) + " bytes of memory; the machine has " +
                     std::to_string(have) + " (lower the resolution or the candidate count)");
}

nlohmann::json Session::baseJson(const std::string& method) const {
  nlohmann::json j;
  j["version"] = RESTIR_VERSION;
  j["simd"] = simd::currentTarget();
  j["command"] = argv_;
  j["scene"] = {{"name", scene_.name}, {"source", scene_.source}, {"hash", hex(scene_.contentHash())}};
  j["method"] = method;
  nlohmann::json params = params_.used();
  const nlohmann::json sceneUsed = sceneParams_.used();
  for (const auto& [k, v] : sceneUsed.items()) params["scene." + k] = v;
  j["params"] = params;
  j["seed"] = opt_.seed;
  j["aov"] = opt_.aov;
  j["width"] = base_.width;
  j["height"] = base_.height;
  j["threads"] = opt_.threads;
  j["triangles"] = scene_.triangles.size();
  j["emitters"] = emitters_.size();
  j["emitters_skipped_zero_area"] = emitters_.skippedZeroArea;
  if (scene_.animated()) {
    j["animated"] = {{"meshes", scene_.animations.size()}, {"fps", opt_.fps}};
    size_t moving = 0;
    for (int32_t a : emitters_.animationOf) moving += a >= 0 ? 1 : 0;
    j["animated"]["moving_emitters"] = moving;
  }
  j["timings_ms"] = {{"load", loadMs_}, {"build", buildMs_}};
  return j;
}

void writeImages(const std::string& stem, const Image& img, float exposure) {
  writeExr(stem + ".exr", img);
  writePng(stem + ".png", img, exposure);
}

size_t writeRun(const std::string& stem, const Image& img, float exposure, nlohmann::json j) {
  const size_t nan = countNonFinite(img);
  j["nan_count"] = nan;
  writeImages(stem, img, exposure);
  writeTextAtomic(stem + ".json", j.dump(2) + "\n");
  return nan;
}

size_t countNonFinite(const Image& img) {
  size_t n = 0;
  for (const Vec3& p : img.pixels) n += isFinite(p) ? 0 : 1;
  return n;
}

int dryRunDone(const Session& s, const std::string& what) {
  std::printf("dry run: %s on %s (%dx%d, %zu triangles, %zu emitters); the command line, scene and keys are valid\n",
              what.c_str(), s.scene().name.c_str(), s.width(), s.height(), s.scene().triangles.size(),
              s.emitters().size());
  return 0;
}

void progress(const std::string& what, uint64_t done, uint64_t total, bool quiet) {
  if (quiet || !isatty(STDERR_FILENO)) return;
  int width = 30, filled = total ? int(width * done / total) : width;
  std::fprintf(stderr, "\r%s [%s%s] %llu/%llu", what.c_str(), std::string(size_t(filled), '#').c_str(),
               std::string(size_t(width - filled), '.').c_str(), (unsigned long long)done, (unsigned long long)total);
  if (done >= total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

}  // namespace restir
