#include "cli/commands.h"

#include "cli/renderer.h"

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "core/counters.h"
#include "core/error.h"
#include "estimators/estimators.h"
#include "render/limit_run.h"
#include "render/parallel.h"

namespace restir {

namespace {
double msNow(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// RMSE of (a - aPrev) - (ref - refPrev): how much more (or less) the image changes from one
/// frame to the next than the true image does (flicker).
double temporalRmse(const Image& a, const Image& aPrev, const Image& ref, const Image& refPrev) {
  double s = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double d =
          (double(a.pixels[i][c]) - aPrev.pixels[i][c]) - (double(ref.pixels[i][c]) - refPrev.pixels[i][c]);
      s += d * d;
    }
  return std::sqrt(s / double(3 * a.pixels.size()));
}

}  // namespace

int runRender(const CommonOptions& common, const RenderOptions& opt, const std::vector<std::string>& argv) {
  if (opt.frames < 1 || opt.frames > 1000000)
    throw InputError("--frames " + std::to_string(opt.frames) + ": expected 1 to 1000000");
  for (int f : opt.saveFrames)
    if (f < 1 || f > opt.frames)
      throw InputError("--save-frames " + std::to_string(f) + ": not in 1.." + std::to_string(opt.frames));
  Renderer renderer(common, opt.method, opt.spp, argv);
  Session& session = renderer.session();
  if (common.dryRun) {
    // The reference image is not read: an earlier command of a script may be what writes it.
    return dryRunDone(session, "render " + std::to_string(opt.frames) + " frame(s) with " + opt.method + ", writing " +
                                   session.stem() + ".exr/.png/.json");
  }
  // The reference: one image, or with {frame} one per frame (read before rendering, so that a
  // bad file fails first).
  const bool perFrame = opt.reference.find("{frame}") != std::string::npos;
  auto readReference = [&](const std::string& path) {
    Image ref = readExr(path);
    if (ref.width != session.width() || ref.height != session.height())
      throw InputError(path + ": reference is " + std::to_string(ref.width) + "x" + std::to_string(ref.height) +
                       ", the render " + std::to_string(session.width()) + "x" + std::to_string(session.height()));
    return ref;
  };
  Image reference;
  std::vector<Image> frameReferences;  // [f]: frame f + 1's, empty where it has none
  if (perFrame) {
    size_t found = 0;
    for (int f = 1; f <= opt.frames; ++f) {
      std::string path = opt.reference;
      path.replace(path.find("{frame}"), 7, std::to_string(f));
      frameReferences.push_back(std::filesystem::exists(path) ? readReference(path) : Image{});
      found += frameReferences.back().pixels.empty() ? 0 : 1;
    }
    if (found == 0)
      throw InputError("--reference " + opt.reference + ": no file for any of frames 1.." + std::to_string(opt.frames));
  } else if (!opt.reference.empty()) {
    reference = readReference(opt.reference);
  }

  nlohmann::json frames = nlohmann::json::array();
  Image previousImage;           // the last frame's image (per-frame references)
  std::vector<double> temporal;  // each frame's temporal_rmse
  auto t0 = std::chrono::steady_clock::now();
  for (int f = 0; f < opt.frames; ++f) {
    const FrameReport r = renderer.step();
    nlohmann::json fr = {{"frame", r.frame + 1}, {"ms", r.ms}, {"stages", r.stages.toJson()}};
    bool save = std::find(opt.saveFrames.begin(), opt.saveFrames.end(), int(r.frame + 1)) != opt.saveFrames.end();
    const Image& ref = perFrame ? frameReferences[r.frame] : reference;
    if (!ref.pixels.empty() || save) {
      Image acc = r.film.mean();
      if (!ref.pixels.empty()) fr["rmse"] = rmse(acc, ref), fr["relmse"] = relMse(acc, ref);
      // Temporal stability: the frame-to-frame change against the references' change.
      if (perFrame && !ref.pixels.empty() && r.frame > 0 && !frameReferences[r.frame - 1].pixels.empty()) {
        fr["temporal_rmse"] = temporalRmse(acc, previousImage, ref, frameReferences[r.frame - 1]);
        temporal.push_back(fr["temporal_rmse"].get<double>());
      }
      if (save) {
        char suffix[32];
        std::snprintf(suffix, sizeof suffix, "_f%04u", r.frame + 1);
        writeImages(session.stem() + suffix, acc, common.exposure);
      }
      if (perFrame) previousImage = std::move(acc);  // last: acc is not used after this
    }
    frames.push_back(fr);
    progress("render " + opt.method, r.frame + 1, uint64_t(opt.frames), common.quiet);
  }
  double renderMs = msNow(t0);
  Image result = renderer.film().mean();
  nlohmann::json j = renderer.json();
  j["frames"] = frames;
  j["timings_ms"]["render"] = renderMs;
  if (!reference.pixels.empty()) {
    j["reference"] = opt.reference;
    j["rmse"] = rmse(result, reference);
    j["relmse"] = relMse(result, reference);
  }
  if (perFrame) {
    j["reference"] = opt.reference;
    const Image& last = frameReferences.back();
    if (!last.pixels.empty()) j["rmse"] = rmse(result, last), j["relmse"] = relMse(result, last);
    if (!temporal.empty()) {
      double sum = 0;
      for (double t : temporal) sum += t;
      j["temporal_rmse"] = sum / double(temporal.size());
    }
  }
  if (const size_t nan = writeRun(session.stem(), result, common.exposure, j); nan > 0)
    std::fprintf(stderr, "warning: %zu non-finite pixels in the image\n", nan);
  return 0;
}

int runReference(const CommonOptions& common, const ReferenceOptions& opt, const std::vector<std::string>& argv) {
  if (opt.relErr < 0 || opt.relErr >= 1)
    throw InputError("--rel-err " + std::to_string(opt.relErr) + ": expected 0 < E < 1");
  int maxSpp = opt.spp > 0 ? opt.spp : (opt.relErr > 0 ? 65536 : 1024);
  if (maxSpp < 1 || maxSpp > (1 << 24))
    throw InputError("--spp " + std::to_string(maxSpp) + ": expected 1 to 16777216");
  if (opt.batch < 1) throw InputError("--batch must be at least 1");
  if (opt.frame < 1 || opt.frame > 1000000)
    throw InputError("--frame " + std::to_string(opt.frame) + ": expected 1 to 1000000");
  Session session(common, argv);
  const uint32_t frame = uint32_t(opt.frame - 1);
  session.holdFrame(frame);  // its pose, kept for every sample
  if (common.dryRun) {
    makeReference(session.context(), session.params());
    session.checkParams();
    session.checkMemory(kFrameBytesPerPixel);
    return dryRunDone(session,
                      "reference of up to " + std::to_string(maxSpp) + " spp, writing " + session.stem() + ".exr");
  }
  Film film(session.width(), session.height());
  auto t0 = std::chrono::steady_clock::now();
  const double relErr =
      renderReference(session, session.cameraAt(frame), ReferenceRequest{uint32_t(maxSpp), opt.relErr, opt.batch}, film,
                      [&](uint64_t n) {
                        progress("reference", n, uint64_t(maxSpp), common.quiet);
                        return true;
                      });
  if (film.count() < uint64_t(maxSpp)) progress("reference", uint64_t(maxSpp), uint64_t(maxSpp), common.quiet);
  double renderMs = msNow(t0);
  Image mean = film.mean(), var = film.varianceOfMean();
  nlohmann::json j = session.baseJson("reference");
  j["spp"] = film.count();
  j["max_spp"] = maxSpp;
  j["rel_err_target"] = opt.relErr;
  j["rel_err"] = relErr;
  j["frame"] = opt.frame;
  j["timings_ms"]["render"] = renderMs;
  j["variance"] = std::filesystem::path(session.stem() + ".var.exr").filename().string();
  writeExr(session.stem() + ".var.exr", var);
  writeRun(session.stem(), mean, common.exposure, j);
  return 0;
}

namespace {
double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  double pos = q * double(v.size() - 1);
  size_t i = size_t(pos);
  double f = pos - double(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}
nlohmann::json summary(const std::vector<double>& v) {
  return {{"median", percentile(v, 0.5)},
          {"min", percentile(v, 0)},
          {"max", percentile(v, 1)},
          {"p25", percentile(v, 0.25)},
          {"p75", percentile(v, 0.75)}};
}
}  // namespace

int runBench(const CommonOptions& common, const BenchOptions& opt, const std::string& out,
             const std::vector<std::string>& argv) {
  if (opt.frames < 1 || opt.frames > 100000)
    throw InputError("--frames " + std::to_string(opt.frames) + ": expected 1 to 100000");
  if (opt.warmup < 0 || opt.warmup > 100000)
    throw InputError("--warmup " + std::to_string(opt.warmup) + ": expected 0 to 100000");
  if (std::filesystem::path(out).extension() != ".json")
    throw InputError("--out " + out + ": expected a path ending in .json");
  const std::filesystem::path outDir = std::filesystem::path(out).parent_path();
  if (!outDir.empty() && !std::filesystem::is_directory(outDir))
    throw InputError("--out " + out + ": directory " + outDir.string() + " does not exist");
  CommonOptions c = common;
  c.out.clear();
  Session session(c, argv);
  RenderContext ctx = session.context();
  auto estimator = makeEstimator(opt.method, ctx, session.params());
  session.checkParams();
  session.checkMemory(kFrameBytesPerPixel + LimitRun::kBytesPerPixel);
  if (common.dryRun) return dryRunDone(session, "bench of " + opt.method + ", writing " + out);
  Film film(session.width(), session.height());
  std::vector<double> ms, limit;
  std::vector<StageTimes> stages;
  // Each timed frame is followed by a limit run of that frame's work, so that frames and limit
  // runs meet the machine in the same state (on a shared machine the load drifts within a
  // run). Each timed limit run comes after an untimed one, so that it finds the caches warm, as
  // back-to-back limit runs (the work's fastest form) do. The limit runs' own rays and
  // evaluations are left out of the frames' counts; what the timed ones counted goes to the
  // JSON (`limit_work`, their mean), to be compared with the frames' (`per_frame`).
  WorkCounters limitWork;
  int limitRuns = 0;
  LimitRun limitFrame(ctx, session.cameraAt(0));
  auto limitRun = [&](const WorkCounters& work) {
    limitFrame.run(work);
    const WorkCounters before = totalCounters();
    const double ms = limitFrame.run(work);
    WorkCounters done = totalCounters();
    done -= before;
    limitWork += done;
    ++limitRuns;
    return ms;
  };
  WorkCounters frameStart = totalCounters(), timedWork;
  const uint32_t total = uint32_t(opt.warmup + opt.frames);
  runFrames(
      ctx, *estimator, total, 1, [&](uint32_t f) { return session.cameraAt(f); }, film,
      [&](const FrameReport& r) {
        if (int(r.frame) >= opt.warmup) {
          WorkCounters work = totalCounters();
          work -= frameStart;
          ms.push_back(r.ms);
          stages.push_back(r.stages);
          timedWork += work;
          limit.push_back(limitRun(work));
        }
        progress("bench " + opt.method, r.frame + 1, total, common.quiet);
        frameStart = totalCounters();
        return true;
      });
  WorkCounters perFrame;
  perFrame.closestRays = timedWork.closestRays / uint64_t(opt.frames);
  perFrame.shadowRays = timedWork.shadowRays / uint64_t(opt.frames);
  perFrame.targetEvals = timedWork.targetEvals / uint64_t(opt.frames);
  // At least three limit runs; where fewer frames were timed, the rest of their mean work.
  while (limit.size() < 3) limit.push_back(limitRun(perFrame));

  nlohmann::json j = session.baseJson(opt.method);
  std::vector<double> primary, candidates, temporal, spatial, shading, update;
  for (const StageTimes& s : stages) {
    update.push_back(s.update);
    primary.push_back(s.primary);
    candidates.push_back(s.candidates);
    temporal.push_back(s.temporal);
    spatial.push_back(s.spatial);
    shading.push_back(s.shading);
  }
  double median = percentile(ms, 0.5), limitMs = percentile(limit, 0.5);
  double pixels = double(session.width()) * session.height();
  j["warmup"] = opt.warmup;
  j["timed_frames"] = opt.frames;
  j["frames_ms"] = ms;
  j["frame_ms"] = summary(ms);
  j["median_ms"] = median;
  j["stages_median_ms"] = {{"primary", percentile(primary, 0.5)},   {"candidates", percentile(candidates, 0.5)},
                           {"temporal", percentile(temporal, 0.5)}, {"spatial", percentile(spatial, 0.5)},
                           {"shading", percentile(shading, 0.5)},   {"update", percentile(update, 0.5)}};
  j["per_frame"] = {{"closest_rays", perFrame.closestRays},
                    {"shadow_rays", perFrame.shadowRays},
                    {"target_evals", perFrame.targetEvals}};
  j["primary_rays_per_s"] = pixels / (percentile(primary, 0.5) / 1000.0);
  j["shadow_rays_per_s"] = double(perFrame.shadowRays) / (median / 1000.0);
  j["limit_ms"] = limitMs;
  j["limit_work"] = {{"closest_rays", limitWork.closestRays / uint64_t(limitRuns)},
                     {"shadow_rays", limitWork.shadowRays / uint64_t(limitRuns)},
                     {"target_evals", limitWork.targetEvals / uint64_t(limitRuns)}};
  j["limit_frames_ms"] = limit;
  j["overhead_ratio"] = median / limitMs;
  j["threads_used"] = threadCount();
  if (const SceneMotion* m = session.motion(); m && !m->timings().empty()) {
    std::vector<double> v, t, e;
    for (const SceneMotion::Timing& x : m->timings())
      v.push_back(x.vertices), t.push_back(x.tracer), e.push_back(x.emitters);
    j["motion_median_ms"] = {
        {"vertices", percentile(v, 0.5)}, {"tracer", percentile(t, 0.5)}, {"emitters", percentile(e, 0.5)}};
  }
  const nlohmann::json stats = estimator->stats();
  for (const auto& [k, v] : stats.items()) j[k] = v;
  writeTextAtomic(out, j.dump(2) + "\n");
  if (!common.quiet)
    std::fprintf(stderr, "%s %s %dx%d: median %.1f ms (min %.1f, max %.1f), limit %.1f ms, overhead %.2f\n",
                 session.scene().name.c_str(), opt.method.c_str(), session.width(), session.height(), median,
                 percentile(ms, 0), percentile(ms, 1), limitMs, median / limitMs);
  return 0;
}

int runExport(const CommonOptions& common, const std::string& dir, const std::vector<std::string>& argv) {
  Session session(common, argv);
  session.checkParams();
  if (common.dryRun) return dryRunDone(session, "export to " + dir);
  Scene s = session.scene();
  s.camera = session.cameraAt(0);
  exportScene(s, dir);
  return 0;
}

}  // namespace restir
