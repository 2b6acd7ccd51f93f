// `restir`: render, reference, bench, export (see `restir --help` and docs/usage.md).
#include <CLI/CLI.hpp>

#include <cstdio>

#include "cli/commands.h"
#include "core/error.h"
#include "estimators/estimators.h"
#include "render/parallel.h"
#include "scene/builtin.h"
#include "simd/targets.h"

using namespace restir;

namespace {
void addCommon(CLI::App* app, CommonOptions& c, bool needOut) {
  std::string scenes;
  for (const auto& n : builtinSceneNames()) scenes += (scenes.empty() ? "" : ", ") + n;
  app->add_option("scene", c.scene, "built-in scene name (" + scenes + ") or a .obj/.gltf/.glb/.json file")->required();
  app->add_option("--width", c.width, "image width in pixels (default: the scene camera's)");
  app->add_option("--height", c.height, "image height in pixels (default: the scene camera's)");
  app->add_option("--seed", c.seed, "random seed; images are a function of (seed, frame, pixel, sample)")
      ->default_val(1);
  app->add_option("--threads", c.threads, "worker threads (0 = all cores); the image does not depend on it")
      ->default_val(0);
  app->add_option("--set", c.sets,
                  "KEY=VALUE option, repeatable: scene.* keys go to the scene generator, others to the method");
  if (needOut) {
    app->add_option("--out", c.out, "output OUT.exr; OUT.png and OUT.json are written beside it")->required();
    app->add_option("--exposure", c.exposure, "exposure of the PNG preview in stops")->default_val(0.0f);
  }
  app->add_option("--aov", c.aov,
                  "what the image holds: full (reflected light and directly seen emission) or reflected (reflected "
                  "light only, as a renderer with hidden emitters writes it)")
      ->default_val("full");
  app->add_option("--fps", c.fps, "animated scenes: frames per second (frame f is at time scene.time + f / fps)")
      ->default_val(30);
  app->add_flag("--quiet", c.quiet, "no progress bar");
  app->add_flag("--dry-run", c.dryRun,
                "check the command line, the scene and every --set key against the method, say what would run, "
                "and write nothing (a --reference image is not read)");
}
}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv, argv + argc);
  CLI::App app{"restir: a CPU research renderer for many-light direct lighting (ReSTIR Lab)"};
  app.require_subcommand(1);
  std::string targets;
  for (const std::string& t : simd::availableTargets()) targets += (targets.empty() ? "" : " ") + t;
  app.set_version_flag("--version", std::string(RESTIR_VERSION) + "\nSIMD targets of this machine, best first: " +
                                        targets + " (RESTIR_SIMD=NAME pins one)");

  CommonOptions common;
  RenderOptions render;
  std::string saveFrames;
  std::string methods;
  for (const auto& n : estimatorNames()) methods += (methods.empty() ? "" : "|") + n;
  auto* r = app.add_subcommand("render", "render direct lighting with one method; writes OUT.exr, OUT.png, OUT.json");
  addCommon(r, common, true);
  r->add_option("--method", render.method, "light sampling method: " + methods)->default_val("power");
  r->add_option("--spp", render.spp, "samples per pixel per frame")->default_val(1);
  r->add_option("--frames", render.frames,
                "frames; the image written is the mean of all frames (animated scenes: of the last frame's samples)")
      ->default_val(1);
  r->add_option("--reference", render.reference,
                "REF.exr: record the RMSE of the accumulated image per frame; a path with {frame} (REF_{frame}.exr) "
                "names one reference per 1-based frame, for animated scenes (frames without a file get none)");
  r->add_option("--save-frames", saveFrames,
                "comma-separated 1-based frames whose accumulated image is also written (OUT_f0001.exr)");

  ReferenceOptions reference;
  auto* ref =
      app.add_subcommand("reference", "unbiased MIS reference (power emitter + cosine BRDF sampling), progressive");
  addCommon(ref, common, true);
  ref->add_option("--spp", reference.spp, "maximum samples per pixel (default 1024, or 65536 with --rel-err)");
  ref->add_option("--rel-err", reference.relErr, "stop once the image's relative standard error is below E");
  ref->add_option("--batch", reference.batch, "samples between convergence checks")->default_val(16);
  ref->add_option("--frame", reference.frame,
                  "1-based frame: its camera and, for animated scenes, its pose (time scene.time + (N - 1) / fps)")
      ->default_val(1);

  BenchOptions bench;
  std::string benchOut;
  auto* be =
      app.add_subcommand("bench", "benchmark a method: warm-up frames, timed frames, stage split, rays/s, limit run");
  addCommon(be, common, false);
  be->add_option("--method", bench.method, "method to time: " + methods)->default_val("restir");
  be->add_option("--warmup", bench.warmup, "untimed frames before timing")->default_val(3);
  be->add_option("--frames", bench.frames, "timed frames")->default_val(20);
  be->add_option("--out", benchOut, "output BENCH.json")->required();

  std::string exportDir;
  auto* ex = app.add_subcommand("export", "write the flattened scene as OBJ+MTL, camera.json and scene.json");
  addCommon(ex, common, false);
  ex->add_option("--out", exportDir, "output directory")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    setThreadCount(common.threads);
    if (!saveFrames.empty()) {
      size_t pos = 0;
      while (pos <= saveFrames.size()) {
        size_t comma = saveFrames.find(',', pos);
        std::string item = saveFrames.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
        size_t used = 0;
        int v = 0;
        try {
          v = std::stoi(item, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != item.size())
          throw InputError("--save-frames '" + saveFrames + "': expected numbers like 1,20");
        render.saveFrames.push_back(v);
        if (comma == std::string::npos) break;
        pos = comma + 1;
      }
    }
    if (common.threads < 0) throw InputError("--threads must be 0 (all) or positive");
    simd::pinFromEnvironment();
    if (*r) return runRender(common, render, args);
    if (*ref) return runReference(common, reference, args);
    if (*ex) return runExport(common, exportDir, args);
    if (*be) return runBench(common, bench, benchOut, args);
  } catch (const InputError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 3;
  }
  return 0;
}
