// Software prefetch of memory ranges, for loops whose next accesses jump where the hardware
// prefetcher does not follow (the next row of a tile or block in the image's buffers).
#pragma once
#include <cstddef>

namespace restir {

/// Prefetches the cache lines of elements [first, first + count) of an array.
template <class T>
inline void prefetchRange(const T* first, size_t count) {
  const char* a = reinterpret_cast<const char*>(first);
  const char* b = reinterpret_cast<const char*>(first + count);
  for (; a < b; a += 64) __builtin_prefetch(a);
  if (count > 0) __builtin_prefetch(b - 1);  // the last line, when `first` is not line-aligned
}

}  // namespace restir
