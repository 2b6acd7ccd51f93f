#include "render/parallel.h"

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <memory>

namespace restir {

namespace {
std::unique_ptr<tbb::global_control> g_control;
int g_threads = 0;
std::atomic<int> g_tileGrain{0};
}  // namespace

void setThreadCount(int threads) {
  g_threads = threads > 0 ? threads : tbb::info::default_concurrency();
  g_control = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(g_threads));
}

int threadCount() { return g_threads > 0 ? g_threads : tbb::info::default_concurrency(); }

void setTileGrain(int blocks) { g_tileGrain.store(std::max(blocks, 0), std::memory_order_relaxed); }
int tileGrain() { return g_tileGrain.load(std::memory_order_relaxed); }

}  // namespace restir
