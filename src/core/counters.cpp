#include "core/counters.h"

#include <tbb/task_scheduler_observer.h>

#include <mutex>
#include <set>

namespace restir {

namespace {
std::mutex g_mutex;
std::set<WorkCounters*>& registry() {
  static std::set<WorkCounters*> r;
  return r;
}
void registerThisThread() {
  std::lock_guard<std::mutex> lock(g_mutex);
  registry().insert(&detail::tlsWork);
}

/// Registers each thread that enters TBB's scheduler (worker threads live until exit).
class CounterObserver final : public tbb::task_scheduler_observer {
 public:
  CounterObserver() { observe(true); }
  void on_scheduler_entry(bool) override { registerThisThread(); }
};
CounterObserver g_observer;
}  // namespace

WorkCounters totalCounters() {
  registerThisThread();
  std::lock_guard<std::mutex> lock(g_mutex);
  WorkCounters sum;
  for (const WorkCounters* c : registry()) sum += *c;
  return sum;
}

}  // namespace restir
