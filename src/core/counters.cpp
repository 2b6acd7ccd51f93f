#include "core/counters.h"

#include <memory>
#include <mutex>
#include <vector>

namespace restir {

namespace {
std::mutex g_mutex;
std::vector<std::shared_ptr<WorkCounters>>& registry() {
  static std::vector<std::shared_ptr<WorkCounters>> r;
  return r;
}
}  // namespace

WorkCounters& localCounters() {
  thread_local std::shared_ptr<WorkCounters> mine = [] {
    auto c = std::make_shared<WorkCounters>();
    std::lock_guard<std::mutex> lock(g_mutex);
    registry().push_back(c);
    return c;
  }();
  return *mine;
}

WorkCounters totalCounters() {
  std::lock_guard<std::mutex> lock(g_mutex);
  WorkCounters sum;
  for (const auto& c : registry()) sum += *c;
  return sum;
}

}  // namespace restir
