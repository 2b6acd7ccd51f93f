// Per-pixel arrays in transparent huge pages. A 1080p frame's G-buffer, reservoirs, image and
// film span about 600 MB, and every stage streams several of them at once: with 4 KB pages that
// is some 150k pages, a new one every 100-200 pixels in each array. Linux gives 2 MB pages to
// ranges marked with madvise(MADV_HUGEPAGE) (Debian's default THP mode is "madvise", so nothing
// else gets them). Elsewhere, or where the kernel refuses, the arrays stay in ordinary pages:
// the allocator changes where the bytes live, never their values.
#pragma once
#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace restir {

/// std::allocator, except that blocks of at least kHugePage bytes are aligned to kHugePage and
/// marked for transparent huge pages before anything touches them.
template <class T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr size_t kHugePage = size_t(2) << 20;

  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) noexcept {}

  T* allocate(size_t n) {
    if (n > size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
    const size_t bytes = n * sizeof(T);
    if (bytes < kHugePage) return static_cast<T*>(::operator new(bytes, std::align_val_t(alignof(T))));
    const size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    void* p = std::aligned_alloc(kHugePage, rounded);
    if (!p) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    (void)madvise(p, rounded, MADV_HUGEPAGE);  // advice only: refused, the pages stay 4 KB
#endif
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) noexcept {
    if (n * sizeof(T) < kHugePage)
      ::operator delete(p, std::align_val_t(alignof(T)));
    else
      std::free(p);
  }
  template <class U>
  bool operator==(const HugePageAllocator<U>&) const noexcept {
    return true;
  }
};

/// A per-pixel array (or any large one that every frame streams).
template <class T>
using PixelArray = std::vector<T, HugePageAllocator<T>>;

}  // namespace restir
