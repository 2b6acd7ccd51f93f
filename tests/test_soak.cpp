// Long runs and reliability: a 2,000-frame restir-bvh soak (finite, flat memory, still
// converging), interrupted runs leave no half-written output, an impossible resolution is
// refused up front, and every fuzzer finding in tests/data/bad/fuzz_* stays an InputError.
//
// RESTIR_SOAK_FRAMES=N makes the soak N frames long (default 2000, about 2 x 2 s in Release).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>
#include <typeinfo>

#include "core/error.h"
#include "render_helpers.h"
#include "test_files.h"

extern char** environ;

using namespace restir;
using namespace restir::test;
namespace fs = std::filesystem;

namespace {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

/// Resident set size in bytes (/proc/self/statm, second field, in pages).
size_t residentBytes() {
  std::ifstream f("/proc/self/statm");
  size_t size = 0, resident = 0;
  f >> size >> resident;
  return resident * size_t(sysconf(_SC_PAGE_SIZE));
}

uint32_t soakFrames() {
  const char* e = std::getenv("RESTIR_SOAK_FRAMES");
  if (!e || !*e) return 2000;
  long v = std::strtol(e, nullptr, 10);
  return v >= 20 ? uint32_t(v) : 20u;
}

Scene smallCity() {
  Params p;
  p.set("emitters", "1500");
  Scene s = loadScene("city", p);
  s.camera.width = 32;
  s.camera.height = 18;
  return s;
}

std::string listDir(const fs::path& d) {
  std::string s;
  for (const auto& e : fs::directory_iterator(d)) {
    s += ' ';
    s += e.path().filename().string();
  }
  return s.empty() ? " (empty)" : s;
}

}  // namespace

// 2,000 frames of restir-bvh (default settings) with a moving camera (temporal reprojection
// every frame), then 2,000 with a static camera (unbiased settings) whose accumulation must keep
// converging to the reference: its RMSE after 2,000 frames is below that after 200.
TEST(Soak, RestirBvhLongRun) {
  const uint32_t frames = soakFrames();
  const uint32_t early = frames / 10;
  Scene s = smallCity();
  RayTracer tracer(s);
  EmitterSet emitters(s);

  // Moving camera: no NaN/Inf, and resident memory flat once warmed up.
  {
    RenderContext ctx{s, tracer, emitters, 7, true};
    Params params;
    std::unique_ptr<Estimator> est = makeEstimator("restir-bvh", ctx, params);
    Film film(s.camera.width, s.camera.height);
    const uint32_t warmup = std::min<uint32_t>(100, frames / 2);
    size_t rssWarm = 0, rssPeak = 0;
    uint32_t firstBadFrame = UINT32_MAX;
    runFrames(
        ctx, *est, frames, 1, [&](uint32_t f) { return orbitCamera(s.camera, 0.5f, f); }, film,
        [&](const FrameReport& r) {
          if (r.frame + 1 == warmup) rssWarm = residentBytes();
          if (r.frame + 1 >= warmup) rssPeak = std::max(rssPeak, residentBytes());
          if (firstBadFrame == UINT32_MAX && r.frame % 50 == 0) {
            for (const Vec3& p : r.film.mean().pixels)
              if (!isFinite(p)) {
                firstBadFrame = r.frame;
                break;
              }
          }
          return true;
        });
    EXPECT_EQ(firstBadFrame, UINT32_MAX) << "non-finite accumulation at frame " << firstBadFrame;
    for (const Vec3& p : film.mean().pixels)
      ASSERT_TRUE(isFinite(p)) << "non-finite pixel after " << frames << " frames";
    size_t rssEnd = residentBytes();
    std::printf("[soak] %u moving frames: RSS after %u frames %.1f MiB, peak %.1f MiB, end %.1f MiB\n", frames, warmup,
                rssWarm / 1048576.0, rssPeak / 1048576.0, rssEnd / 1048576.0);
    // 16 MiB of slack: the per-pixel state at 32x18 is well under 1 MiB, so this is allocator
    // and thread-pool noise (malloc arenas, TBB worker caches); a leak of one Vec3 per pixel per
    // frame (6.75 KiB x 2000 frames = 13 MiB) is the smallest leak it could miss. Under ASan
    // (quarantine) or TSan RSS says nothing about leaks: LeakSanitizer checks those builds.
    if (!kSanitized) {
      EXPECT_LT(double(rssPeak) - double(rssWarm), 16.0 * 1048576.0) << "resident memory grew";
    }
  }

  // Static camera: the error against the reference keeps falling from frame `early` to the end.
  {
    RenderSpec refSpec;
    refSpec.spp = kSanitized ? 1024 : 8192;
    refSpec.seed = 1000003;
    refSpec.jitter = false;
    Image ref = renderWith(s, tracer, emitters, "reference", refSpec).mean;

    // The unbiased configuration: the default (truncated BVH pmf, biased reuse weights)
    // converges to a slightly different image, and its RMSE plateaus at the bias (about 0.045
    // here, from frame 50 on), which would hide a convergence failure.
    RenderContext ctx{s, tracer, emitters, 11, false};
    Params params;
    for (const char* kv : {"bvh.mode=defensive", "reuse.weights=unbiased", "bvh.threshold=0.01"})
      params.setFromString(kv);
    std::unique_ptr<Estimator> est = makeEstimator("restir-bvh", ctx, params);
    Film film(s.camera.width, s.camera.height);
    Image atEarly;
    runFrames(
        ctx, *est, frames, 1, [&](uint32_t) { return s.camera; }, film,
        [&](const FrameReport& r) {
          if (r.frame + 1 == early) atEarly = r.film.mean();
          return true;
        });
    Image atEnd = film.mean();
    for (const Vec3& p : atEnd.pixels) ASSERT_TRUE(isFinite(p));
    double eEarly = rmse(atEarly, ref), eEnd = rmse(atEnd, ref);
    std::printf("[soak] static camera: RMSE vs reference after %u frames %.5g, after %u frames %.5g\n", early, eEarly,
                frames, eEnd);
    EXPECT_LT(eEnd, eEarly) << "the accumulation stopped converging";
  }
}

namespace {
/// Starts `restir ARGS...` with stdout/stderr to /dev/null; returns its pid.
pid_t spawnRestir(const std::vector<std::string>& args) {
  std::vector<std::string> all{RESTIR_BINARY};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  // The default action for SIGINT in the child: a shell starts background jobs with SIGINT
  // ignored, and the child would inherit that.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t def;
  sigemptyset(&def);
  sigaddset(&def, SIGINT);
  posix_spawnattr_setsigdefault(&attr, &def);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF);
  pid_t pid = -1;
  int rc = posix_spawn(&pid, argv[0], &fa, &attr, argv.data(), environ);
  posix_spawnattr_destroy(&attr);
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}

void interruptAndCheck(int sig) {
  fs::path d = tempDir("soak", sig == SIGINT ? "sigint" : "sigkill");
  pid_t pid = spawnRestir({"render", "city", "--frames", "1000", "--width", "320", "--height", "180", "--quiet",
                           "--out", (d / "X.exr").string()});
  ASSERT_GT(pid, 0) << "cannot start " << RESTIR_BINARY;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  int status = 0;
  pid_t done = waitpid(pid, &status, WNOHANG);
  if (done == 0) {
    ASSERT_EQ(kill(pid, sig), 0);
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
  }
  ASSERT_EQ(done, 0) << "the render finished (or failed) within 0.5 s, nothing was interrupted; exit status " << status
                     << "; directory:" << listDir(d);
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == sig) << "status " << status;
  for (const char* name : {"X.exr", "X.json", "X.png"})
    EXPECT_FALSE(fs::exists(d / name)) << name << " exists after signal " << sig << ":" << listDir(d);
  if (sig != SIGKILL) {
    for (const char* name : {".X.exr.partial", ".X.json.partial", ".X.png.partial"})
      EXPECT_FALSE(fs::exists(d / name)) << name << " left behind after signal " << sig << ":" << listDir(d);
  }
  fs::remove_all(d);
}
}  // namespace

TEST(Soak, InterruptedRenderLeavesNoOutputSigint) { interruptAndCheck(SIGINT); }
TEST(Soak, InterruptedRenderLeavesNoOutputSigkill) { interruptAndCheck(SIGKILL); }

TEST(Soak, HugeResolutionRefusedUpFront) {
  // 16384^2 pixels x ~200 bytes per pixel = 53 GB; checkMemory refuses above 80% of RAM.
  long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGE_SIZE);
  double phys = double(pages) * double(pageSize);
  if (phys * 0.8 > 16384.0 * 16384.0 * 200.0) GTEST_SKIP() << "this machine has enough memory for 16384x16384";
  fs::path d = tempDir("soak", "huge");
  std::string cmd = std::string(RESTIR_BINARY) + " render cornell --width 16384 --height 16384 --quiet --out " +
                    (d / "h.exr").string() + " 2>&1";
  auto t0 = std::chrono::steady_clock::now();
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  int status = pclose(p);
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(WIFEXITED(status)) << out;
  EXPECT_EQ(WEXITSTATUS(status), 2) << out;
  EXPECT_NE(out.find("bytes"), std::string::npos) << out;
  EXPECT_TRUE(fs::is_empty(d)) << listDir(d);
  EXPECT_LT(seconds, 30.0) << "refusal was not up front";
  fs::remove_all(d);
}

// Inputs found by the fuzzers (fuzz/, scripts/reliability.sh) are kept as
// tests/data/bad/fuzz_<target>_*: each must stay a clean InputError.
TEST(Soak, FuzzFindingsAreInputErrors) {
  fs::path bad = fs::path(RESTIR_SOURCE_DIR) / "tests/data/bad";
  int n = 0;
  for (const auto& e : fs::directory_iterator(bad)) {
    std::string name = e.path().filename().string();
    std::string ext = e.path().extension().string();
    if (name.rfind("fuzz_", 0) != 0 || !(ext == ".obj" || ext == ".gltf" || ext == ".glb" || ext == ".json")) continue;
    ++n;
    Params params;
    try {
      Scene sc = loadScene(e.path().string(), params);
      ADD_FAILURE() << name << ": loaded without an error";
    } catch (const InputError& err) {
      EXPECT_NE(std::string(err.what()).find(name), std::string::npos)
          << name << ": message does not name the file: " << err.what();
    } catch (const std::exception& err) {
      ADD_FAILURE() << name << ": " << typeid(err).name() << " instead of InputError: " << err.what();
    }
  }
  std::printf("[soak] %d fuzzer findings checked\n", n);
}
