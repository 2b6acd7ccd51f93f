// Counter-based random numbers. Every value is a pure function of
// (seed, frame, pixel, sample, dimension), so images do not depend on thread count or order.
#pragma once
#include <cstdint>

#include "core/math.h"
#include "simd/kernels.h"

namespace restir {

/// 64-bit finaliser (splitmix64): a bijective, well-mixing hash.
inline uint64_t mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

/// The part of a Sampler's key that one (seed, frame) shares: computed once per frame, it
/// saves two of the four hashes of every pixel's key.
struct FrameKey {
  uint64_t key;
  FrameKey(uint64_t seed, uint32_t frame) : key(mix64(mix64(seed) ^ frame)) {}
};

/// Stream of uniform numbers for one (seed, frame, pixel, sample); the dimension counts up.
class Sampler {
 public:
  Sampler(FrameKey f, uint64_t pixel, uint32_t sample, uint32_t firstDim = 0)
      : key_(keyOf(f, pixel, sample)), dim_(firstDim) {}
  Sampler(uint64_t seed, uint32_t frame, uint64_t pixel, uint32_t sample, uint32_t firstDim = 0)
      : Sampler(FrameKey(seed, frame), pixel, sample, firstDim) {}
  /// The stream with key `key` (keyOf() or key()) from dimension `dim` on.
  static Sampler resume(uint64_t key, uint32_t dim) { return Sampler(key, dim); }
  /// The key of the stream of (f, pixel, sample), for code that runs several pixels' streams
  /// side by side.
  static uint64_t keyOf(FrameKey f, uint64_t pixel, uint32_t sample) { return mix64(mix64(f.key ^ pixel) ^ sample); }
  /// Uniform in [0, 1): 24 random bits.
  float next() { return first(hash(key_, dim_++)); }
  /// Uniform in [0, 1) with 53 bits.
  double nextDouble() { return double(hash(key_, dim_++) >> 11) * 0x1p-53; }
  /// Uniform integer in [0, n), n > 0.
  uint32_t nextIndex(uint32_t n) {
    uint64_t r = hash(key_, dim_++) >> 32;
    return uint32_t((r * n) >> 32);
  }
  /// Two uniform numbers in [0, 1) (24 bits each) from one hash: one dimension.
  Vec2 next2() { return pair(hash(key_, dim_++)); }
  /// The hashes of the next n dimensions (a loop that vectorises): pair(h[i]) is what the
  /// i-th of n calls to next2() would return.
  void nextHashes(uint64_t* h, int n) {
    const uint64_t key = key_;
    const uint32_t d0 = dim_;
    if (!simd::hashes(key, d0, n, h))
      for (int i = 0; i < n; ++i) h[i] = hash(key, d0 + uint32_t(i));
    dim_ += uint32_t(n);
  }
  /// The hash of dimension `dim` of the stream with key `key` (what every draw is made of), for
  /// code that runs several pixels' streams side by side.
  static uint64_t hash(uint64_t key, uint32_t dim) { return mix64(key ^ (uint64_t(dim) * kDimStep)); }
  static constexpr uint64_t kDimStep = 0xd1b54a32d192ed03ull;  // odd: distinct dimensions, distinct words
  uint64_t key() const { return key_; }
  /// next2()'s two numbers from one hash: the high and the low 24 of its upper 56 bits
  /// (first() alone is next()'s number).
  static float first(uint64_t h) { return float(h >> 40) * 0x1p-24f; }
  static float second(uint64_t h) { return float((h >> 8) & 0xffffffu) * 0x1p-24f; }
  static Vec2 pair(uint64_t h) { return {first(h), second(h)}; }
  uint32_t dimension() const { return dim_; }
  /// Continues the stream at dimension `dim` (after a block of hashes of which only a prefix
  /// was used).
  void seek(uint32_t dim) { dim_ = dim; }

 private:
  Sampler(uint64_t key, uint32_t dim) : key_(key), dim_(dim) {}
  uint64_t key_;
  uint32_t dim_;
};

}  // namespace restir
