// The schedules determinism tests render under (render/parallel.h): one thread or all, tiles
// cut by TBB's auto partitioner or by its simple one after every block, or every second or
// third one (setTileGrain), so that each thread gets other blocks.
#pragma once
#include "render/parallel.h"

namespace restir {

struct Schedule {
  int threads, grain;  // setThreadCount, setTileGrain
};
inline constexpr Schedule kSchedules[] = {{1, 0}, {0, 0}, {0, 1}, {0, 2}, {0, 3}};

/// fn(schedule) under each of kSchedules in turn, in their order; all threads and the auto
/// partitioner again after.
template <class Fn>
void forEachSchedule(Fn&& fn) {
  for (const Schedule& at : kSchedules) {
    setThreadCount(at.threads);
    setTileGrain(at.grain);
    fn(at);
  }
  setThreadCount(0);
  setTileGrain(0);
}

}  // namespace restir
