// Arrays of many megabytes read at random (the emitter records, the G-buffer, the reservoirs)
// on transparent huge pages where the system offers them (Linux with THP in `madvise` or
// `always` mode): with 4 KiB pages such reads miss the TLB, with 2 MiB pages far less.
// Elsewhere, or where the kernel declines, the memory is ordinary and only aligned.
#pragma once
#include <cstddef>
#include <cstdlib>
#include <memory>
#include <new>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace restir {

/// std::allocator below kHugePage bytes; above, 2 MiB-aligned memory advised as huge pages.
template <class T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr size_t kHugePage = size_t(2) << 20;

  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) {}

  T* allocate(size_t n) {
    if (n * sizeof(T) < kHugePage) return std::allocator<T>().allocate(n);
    const size_t bytes = (n * sizeof(T) + kHugePage - 1) / kHugePage * kHugePage;
    void* p = std::aligned_alloc(kHugePage, bytes);
    if (!p) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    madvise(p, bytes, MADV_HUGEPAGE);  // a hint: refused (THP off), the pages stay 4 KiB
#endif
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) {
    if (n * sizeof(T) < kHugePage)
      std::allocator<T>().deallocate(p, n);
    else
      std::free(p);
  }
  template <class U>
  bool operator==(const HugePageAllocator<U>&) const {
    return true;
  }
};

/// A std::vector whose storage, once it spans megabytes, sits on huge pages.
template <class T>
using LargeArray = std::vector<T, HugePageAllocator<T>>;

}  // namespace restir
