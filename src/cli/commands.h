// `restir` subcommands. Each returns the process exit code; bad input throws InputError.
#pragma once
#include <string>
#include <vector>

#include "cli/session.h"

namespace restir {

struct RenderOptions {
  std::string method = "power";
  int spp = 1;
  int frames = 1;
  std::string reference;        // REF.exr for per-frame RMSE; with {frame}, one per 1-based frame
  std::vector<int> saveFrames;  // 1-based frames written as images
};
int runRender(const CommonOptions& common, const RenderOptions& opt, const std::vector<std::string>& argv);

struct ReferenceOptions {
  int spp = 0;        // maximum samples per pixel (0: 65536 when --rel-err is given, else 1024)
  double relErr = 0;  // stop when the image's relative standard error is below this
  int batch = 16;     // samples between convergence checks
  int frame = 1;      // 1-based frame whose camera and pose are rendered
};
int runReference(const CommonOptions& common, const ReferenceOptions& opt, const std::vector<std::string>& argv);

struct BenchOptions {
  std::string method = "restir";
  int warmup = 3;   // untimed frames first
  int frames = 20;  // timed frames
};
/// Writes OUT (a .json path): frame-time statistics, stage split, rays per second and the
/// limit run (median_ms, limit_ms, overhead_ratio).
int runBench(const CommonOptions& common, const BenchOptions& opt, const std::string& out,
             const std::vector<std::string>& argv);

int runExport(const CommonOptions& common, const std::string& dir, const std::vector<std::string>& argv);

}  // namespace restir
