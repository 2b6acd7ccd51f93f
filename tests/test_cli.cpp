// The `restir` command line: outputs and their JSON keys, determinism across thread counts,
// and one clear message, a non-zero exit and no output file for each kind of bad input.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "render/image_io.h"
#include "test_files.h"

namespace fs = std::filesystem;
using restir::test::data;
using restir::test::tempDir;

namespace {
struct Result {
  int code;
  std::string output;  // stdout and stderr
};

Result run(const std::string& args) {
  std::string cmd = std::string(RESTIR_BINARY) + " " + args + " 2>&1";
  Result r{0, ""};
  FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

/// Bad input: non-zero exit, the message contains `expect`, and no output file appears.
void expectBadInput(const std::string& args, const std::string& expect) {
  fs::path d = tempDir("cli", "bad");
  Result r = run(args + " --out " + (d / "out.exr").string());
  EXPECT_EQ(r.code, 2) << args << "\n" << r.output;
  EXPECT_NE(r.output.find(expect), std::string::npos) << args << "\nexpected '" << expect << "' in:\n" << r.output;
  EXPECT_TRUE(fs::is_empty(d)) << args << ": wrote output despite the error";
  fs::remove_all(d);
}
}  // namespace

TEST(Cli, RenderWritesExrPngJsonWithKeys) {
  fs::path d = tempDir("cli", "render");
  Result r = run("render cornell --method power --spp 4 --width 32 --height 32 --seed 3 --quiet --out " +
                 (d / "c.exr").string());
  ASSERT_EQ(r.code, 0) << r.output;
  ASSERT_TRUE(fs::exists(d / "c.exr"));
  ASSERT_TRUE(fs::exists(d / "c.png"));
  std::ifstream f(d / "c.json");
  nlohmann::json j = nlohmann::json::parse(f);
  for (const char* k : {"scene", "method", "params", "seed", "width", "height", "spp", "triangles", "emitters",
                        "nan_count", "timings_ms", "version", "frames"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_TRUE(j["scene"].contains("name") && j["scene"].contains("hash"));
  for (const char* k : {"load", "build", "render"}) EXPECT_TRUE(j["timings_ms"].contains(k)) << k;
  EXPECT_EQ(j["nan_count"], 0);
  EXPECT_EQ(j["emitters"], 2);
  EXPECT_EQ(j["width"], 32);
  restir::Image img = restir::readExr((d / "c.exr").string());
  EXPECT_EQ(img.width, 32);
  fs::remove_all(d);
}

TEST(Cli, SameImageWithOneThreadAndAll) {
  fs::path d = tempDir("cli", "threads");
  for (const std::string method : {"power", "restir-bvh"}) {
    std::string base = "render cornell --method " + method + " --frames 3 --width 48 --height 40 --quiet";
    ASSERT_EQ(run(base + " --threads 1 --out " + (d / "a.exr").string()).code, 0);
    ASSERT_EQ(run(base + " --threads 0 --out " + (d / "b.exr").string()).code, 0);
    restir::Image a = restir::readExr((d / "a.exr").string()), b = restir::readExr((d / "b.exr").string());
    ASSERT_EQ(a.pixels.size(), b.pixels.size());
    for (size_t i = 0; i < a.pixels.size(); ++i)
      for (int c = 0; c < 3; ++c) ASSERT_EQ(a.pixels[i][c], b.pixels[i][c]) << method << " pixel " << i;
  }
  fs::remove_all(d);
}

TEST(Cli, ReferenceWritesMeanVarianceAndSummary) {
  fs::path d = tempDir("cli", "reference");
  Result r =
      run("reference cornell --width 16 --height 16 --rel-err 0.2 --batch 4 --quiet --out " + (d / "r.exr").string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(d / "r.exr") && fs::exists(d / "r.var.exr") && fs::exists(d / "r.png"));
  std::ifstream f(d / "r.json");
  nlohmann::json j = nlohmann::json::parse(f);
  EXPECT_LE(j["rel_err"].get<double>(), 0.2);
  EXPECT_GT(j["spp"].get<int>(), 1);
  fs::remove_all(d);
}

TEST(Cli, ExportRoundTripRendersTheSameImage) {
  fs::path d = tempDir("cli", "export");
  ASSERT_EQ(run("export cornell --out " + (d / "x").string()).code, 0);
  for (const char* f : {"scene.obj", "scene.mtl", "camera.json", "scene.json"})
    EXPECT_TRUE(fs::exists(d / "x" / f)) << f;
  std::string args = " --method power --spp 2 --width 24 --height 24 --quiet --out ";
  ASSERT_EQ(run("render cornell" + args + (d / "a.exr").string()).code, 0);
  ASSERT_EQ(run("render " + (d / "x" / "scene.json").string() + args + (d / "b.exr").string()).code, 0);
  restir::Image a = restir::readExr((d / "a.exr").string()), b = restir::readExr((d / "b.exr").string());
  EXPECT_LT(restir::rmse(a, b), 1e-5);
  fs::remove_all(d);
}

TEST(Cli, BadInputMessages) {
  expectBadInput("render cornell --method nosuch", "unknown method 'nosuch'");
  expectBadInput("render cornell --set bogus.key=1", "bogus.key=1: unknown key");
  expectBadInput("render cornell --set scene.bogus=1", "bogus=1: unknown key");
  expectBadInput("render cornell --set reuse.k=3", "reuse.k=3: unknown key");  // not a key of `power`
  expectBadInput("render cornell --method restir --set reuse.weights=maybe",
                 "expected one of biased|unbiased|pairwise|support");
  expectBadInput("render cornell --method restir --set candidates.count=abc", "not an integer");
  expectBadInput("render cornell --set noequals", "expected key=value");
  expectBadInput("render cornell --width 0", "resolution 0x256 out of range");
  expectBadInput("render cornell --width 100000", "out of range");
  expectBadInput("render cornell --spp 0", "--spp 0");
  expectBadInput("render cornell --spp 100000000", "--spp 100000000");
  expectBadInput("render cornell --frames 0", "--frames 0");
  expectBadInput("render cornell --method restir --spp 4", "use --frames");
  expectBadInput("render cornell --save-frames 1,x", "--save-frames");
  expectBadInput("render cornell --frames 2 --save-frames 3", "--save-frames 3");
  expectBadInput("render /nonexistent/scene.obj", "/nonexistent/scene.obj: no such file");
  expectBadInput("render " + data("loaders/tri.gltf") + " --reference /nonexistent.exr",
                 "/nonexistent.exr: no such file");
  expectBadInput("reference cornell --rel-err 2", "--rel-err");
  // Animated scenes.
  expectBadInput("render cornell --fps 0", "--fps 0");
  expectBadInput("render cornell --aov depth", "--aov depth: expected full or reflected");
  expectBadInput("reference cornell --frame 0", "--frame 0");
  expectBadInput(
      "render fairground --set scene.emitters=1000 --set scene.animate=true --frames 2 --reference "
      "/nonexistent_{frame}.exr",
      "no file for any of frames 1..2");
  expectBadInput(
      "render fairground --set scene.emitters=1000 --set scene.animate=true --method restir-bvh --set "
      "bvh.boxes=visibility",
      "bvh.boxes=visibility needs rays");
  expectBadInput(
      "render fairground --set scene.emitters=1000 --set scene.animate=true --method restir --set "
      "reuse.weights=unbiased --set reuse.visibility=true",
      "reuse.visibility=true needs the previous frame's geometry");
  expectBadInput(
      "render fairground --set scene.emitters=1000 --set scene.animate=true --method restir-bvh --set "
      "bvh.update=sometimes",
      "bvh.update");
  // Spatial passes after the first reuse reservoirs from farther away: unbiased weights need
  // every domain to be all emitters, and own BSDF candidates a second reservoir per pass.
  expectBadInput("render cornell --method restir-bvh --set reuse.weights=pairwise --set reuse.passes=2",
                 "reuse.passes=2 with reuse.weights=pairwise needs a candidate source with full support");
  expectBadInput(
      "render cornell --method restir --set candidates.bsdf=2 --set candidates.bsdf_reuse=own --set reuse.passes=2",
      "does not take candidates.bsdf_reuse=own");
  expectBadInput("render cornell --method restir --set reuse.passes=9", "reuse.passes");
  expectBadInput("render cornell --method restir --set reuse.passes_share=1.5", "reuse.passes_share");
  expectBadInput("render cornell --method ris --set candidates.stratify=true",
                 "candidates.stratify=true needs a candidate source that stratifies its draws");
  expectBadInput("render cornell --width 100 --reference " + data("../../tests/data/nonexistent.exr"), "no such file");
  // Bad scene files name the file (the loader tests check lines and keys in detail).
  for (const auto& entry : fs::directory_iterator(data("bad"))) {
    std::string ext = entry.path().extension().string();
    if (ext != ".obj" && ext != ".gltf" && ext != ".glb" && ext != ".json") continue;
    expectBadInput("render " + entry.path().string(), entry.path().filename().string());
  }
}

TEST(Cli, AnimatedSceneWithPerFrameReferences) {
  // References of frames 1 and 2 of an animated scene (reference --frame N), then a render
  // against REF_{frame}.exr that also saves frame 1: per-frame RMSE, temporal_rmse, and none
  // for frame 3 (no file).
  fs::path d = tempDir("cli", "anim");
  const std::string scene = "fairground --set scene.emitters=1000 --set scene.animate=true --width 48 --height 27";
  for (int f : {1, 2}) {
    Result r = run("reference " + scene + " --frame " + std::to_string(f) + " --spp 8 --quiet --out " +
                   (d / ("ref_" + std::to_string(f) + ".exr")).string());
    ASSERT_EQ(r.code, 0) << r.output;
  }
  Result r = run("render " + scene + " --method restir --frames 3 --save-frames 1 --quiet --reference " +
                 (d / "ref_{frame}.exr").string() + " --out " + (d / "out.exr").string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(d / "out_f0001.exr"));
  std::ifstream in(d / "out.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j["frames"].size(), 3u);
  EXPECT_TRUE(j["frames"][0].contains("rmse"));
  EXPECT_FALSE(j["frames"][0].contains("temporal_rmse"));  // no frame before it
  EXPECT_TRUE(j["frames"][1].contains("temporal_rmse"));
  EXPECT_FALSE(j["frames"][2].contains("rmse"));  // no reference of frame 3
  EXPECT_GT(j["frames"][1]["stages"]["update"].get<double>(), 0.0);
  EXPECT_EQ(j["animated"]["moving_emitters"].get<int>() > 0, true);
  std::ifstream rin(d / "ref_2.json");
  EXPECT_EQ(nlohmann::json::parse(rin)["frame"].get<int>(), 2);
  fs::remove_all(d);
}

TEST(Cli, AovReflectedLeavesOutDirectlySeenEmission) {
  // Same seed, same samples: full - reflected is exactly the emission of the pixels that see the
  // light (cornell's light: radiance (17, 12, 4)), zero elsewhere.
  fs::path d = tempDir("cli", "aov");
  for (const char* aov : {"full", "reflected"}) {
    Result r = run(std::string("render cornell --width 64 --height 64 --spp 2 --quiet --aov ") + aov + " --out " +
                   (d / (std::string(aov) + ".exr")).string());
    ASSERT_EQ(r.code, 0) << r.output;
  }
  const restir::Image full = restir::readExr((d / "full.exr").string()),
                      refl = restir::readExr((d / "reflected.exr").string());
  int lightPixels = 0;
  for (size_t i = 0; i < full.pixels.size(); ++i) {
    const restir::Vec3 e = full.pixels[i] - refl.pixels[i];
    const bool light = e.x > 1.0f;
    lightPixels += light;
    const restir::Vec3 want = light ? restir::Vec3(17.0f, 12.0f, 4.0f) * (e.x / 17.0f) : restir::Vec3(0.0f);
    for (int c = 0; c < 3; ++c) ASSERT_NEAR(e[c], want[c], 1e-3f * (1.0f + want[c])) << "pixel " << i;
  }
  EXPECT_GT(lightPixels, 0);
  std::ifstream in(d / "reflected.json");
  EXPECT_EQ(nlohmann::json::parse(in)["aov"], "reflected");
  fs::remove_all(d);
}

TEST(Cli, OptionalGltfExtensionIsOneWarning) {
  Result r = run("render " + data("loaders/ext_optional.gltf") + " --dry-run --out /tmp/unused.exr");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("optional extensions not implemented, ignored: EXT_made_up_optional"), std::string::npos)
      << r.output;
}

TEST(Cli, OutputPathMustBeExr) {
  Result r = run("render cornell --out /tmp/x.png");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("expected a path ending in .exr"), std::string::npos) << r.output;
}

TEST(Cli, SceneWithoutEmittersRendersBlackWithWarning) {
  fs::path d = tempDir("cli", "dark");
  std::ofstream(d / "dark.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  Result r =
      run("render " + (d / "dark.obj").string() + " --width 8 --height 8 --quiet --out " + (d / "o.exr").string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("no emitters"), std::string::npos) << r.output;
  restir::Image img = restir::readExr((d / "o.exr").string());
  for (const auto& p : img.pixels) EXPECT_EQ(p.x + p.y + p.z, 0.0f);
  fs::remove_all(d);
}

/// The JSON of `restir bench ARGS --quiet --out DIR/b.json` (null, and a failure, if it fails).
nlohmann::json benchJson(const std::string& args, const fs::path& d) {
  Result r = run("bench " + args + " --quiet --out " + (d / "b.json").string());
  EXPECT_EQ(r.code, 0) << r.output;
  if (r.code != 0) return nullptr;
  std::ifstream f(d / "b.json");
  return nlohmann::json::parse(f);
}

TEST(Cli, BenchWritesTimingsAndLimitRun) {
  fs::path d = tempDir("cli", "bench");
  nlohmann::json j = benchJson(
      "cornell --method restir-bvh --set bvh.boxes=visibility --set bvh.small=false --width 32 --height 32 --warmup 1 "
      "--frames 3",
      d);
  ASSERT_FALSE(j.is_null());
  for (const char* k : {"median_ms", "limit_ms", "overhead_ratio", "frame_ms", "stages_median_ms", "per_frame",
                        "primary_rays_per_s", "shadow_rays_per_s", "bvh_build_ms", "relevant_mean"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["frames_ms"].size(), 3u);
  EXPECT_GT(j["overhead_ratio"].get<double>(), 0.0);
  // Every pixel traces one primary ray per frame; restir evaluates at least M targets per hit.
  EXPECT_GE(j["per_frame"]["closest_rays"].get<uint64_t>(), 32u * 32u);
  EXPECT_GT(j["per_frame"]["target_evals"].get<uint64_t>(), 32u * 32u);
  EXPECT_EQ(j["limit_frames_ms"].size(), 3u);
  // Temporal reuse runs inside the candidate pass here (biased, in lanes); the split still
  // gives it its time. Every timed frame has a previous one.
  EXPECT_GT(j["stages_median_ms"]["temporal"].get<double>(), 0.0);
  EXPECT_GT(j["stages_median_ms"]["candidates"].get<double>(), 0.0);
  // The region cache (not the small-set path, which has none): some point ran a query (the
  // first of each cube), most did not.
  EXPECT_GT(j["region_queries_per_point"].get<double>(), 0.0);
  EXPECT_LT(j["region_queries_per_point"].get<double>(), 0.5);
  EXPECT_EQ(run("bench cornell --out " + (d / "b.txt").string()).code, 2);
  fs::remove_all(d);
}

TEST(Cli, BenchLimitRunDoesTheFramesWork) {
  // The limit run must do the frames' counted work: the same closest-hit and shadow rays and
  // target evaluations. city's camera sees sky, where a frame does nothing beyond the primary
  // ray, so work shared out over all pixels rather than the surface pixels falls short. Each
  // timed limit run does its frame's counts, or one fewer where the shares' rounding takes one
  // away; the means over three frames then differ by at most one.
  fs::path d = tempDir("cli", "benchlimit");
  nlohmann::json j =
      benchJson("city --method restir --width 96 --height 54 --warmup 1 --frames 3 --set film.jitter=false", d);
  ASSERT_FALSE(j.is_null());
  ASSERT_TRUE(j.contains("limit_work"));
  EXPECT_LT(j["per_frame"]["shadow_rays"].get<uint64_t>(), 96u * 54u);  // sky pixels shade nothing
  for (const char* k : {"closest_rays", "shadow_rays", "target_evals"}) {
    const int64_t frame = j["per_frame"][k].get<int64_t>(), limit = j["limit_work"][k].get<int64_t>();
    EXPECT_GT(frame, 0) << k;
    EXPECT_LE(std::llabs(frame - limit), 1) << k << ": frame " << frame << ", limit run " << limit;
  }
  fs::remove_all(d);
}

TEST(Cli, BenchCountsOnlyTheFramesWork) {
  // ris traces one closest-hit ray per pixel (its primary ray) and evaluates M = 32 targets per
  // surface pixel: the per-frame counts are exactly that, although a limit run of the same
  // work follows every timed frame.
  fs::path d = tempDir("cli", "benchcount");
  nlohmann::json j =
      benchJson("cornell --method ris --width 32 --height 32 --warmup 1 --frames 2 --set film.jitter=false", d);
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j["per_frame"]["closest_rays"].get<uint64_t>(), 32u * 32u);
  const uint64_t evals = j["per_frame"]["target_evals"].get<uint64_t>();
  EXPECT_EQ(evals % 32u, 0u);
  EXPECT_GT(evals, 0u);
  EXPECT_LE(evals, 32u * 32u * 32u);
  EXPECT_EQ(j["limit_frames_ms"].size(), 3u);  // two after the frames, one more of their mean work
  fs::remove_all(d);
}

// --dry-run checks the command line, the scene and the keys of every subcommand, and writes
// nothing; a bad key still fails as it would in a real run.
TEST(Cli, DryRunChecksAndWritesNothing) {
  fs::path d = tempDir("cli", "dry");
  const std::string out = (d / "x.exr").string();
  for (const std::string& args :
       {"render city --method restir-bvh --frames 20 --set bvh.mode=defensive --reference " + (d / "ref.exr").string() +
            " --out " + out,
        "render mess --method ris --set candidates.source=bvh --out " + out,
        "reference cornell --rel-err 0.01 --out " + out,
        "bench city --method restir --width 1920 --height 1080 --out " + (d / "b.json").string(),
        "export city --out " + (d / "export").string()}) {
    Result r = run(args + " --dry-run");
    EXPECT_EQ(r.code, 0) << args << "\n" << r.output;
    EXPECT_NE(r.output.find("dry run:"), std::string::npos) << args << "\n" << r.output;
  }
  EXPECT_TRUE(fs::is_empty(d)) << "a dry run wrote a file";
  expectBadInput("render city --method restir --set bvh.mode=defensive --dry-run", "bvh.mode");
  Result r = run("bench cornell --out " + (d / "no_such_dir" / "b.json").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("does not exist"), std::string::npos) << r.output;
  expectBadInput("render city --method restir --set candidates.source=lightcuts --dry-run",
                 "expected one of uniform|power|bvh|tree|grid");
  fs::remove_all(d);
}
