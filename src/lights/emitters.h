// Emissive triangles as light sources, and the emitter-selection pmfs (uniform, power).
// A light sample y is (emitter index, barycentrics); its density is in area measure on the
// emitter: p(y) = P(emitter) / area(emitter).
#pragma once
#include <algorithm>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "core/large_array.h"
#include "core/math.h"
#include "core/sampling.h"
#include "scene/scene.h"

namespace restir {

/// One cache line per emitter: candidate loops fetch emitters at random.
struct alignas(64) Emitter {
  Vec3 p0, e1, e2;  // vertex 0 and the edges to vertices 1 and 2
  Vec3 n;           // unit front normal, cross(e1, e2) direction
  Vec3 Le;          // emitted radiance (front side, or both sides when two-sided)
  Vec3 point(Vec2 b) const { return p0 + e1 * b.x + e2 * b.y; }
  Vec3 centroid() const { return point({1.0f / 3.0f, 1.0f / 3.0f}); }
  /// The distance from the centroid to the farthest vertex.
  float boundingRadius() const {
    const Vec3 c = centroid();
    return std::max({length(p0 - c), length(p0 + e1 - c), length(p0 + e2 - c)});
  }
  float area() const { return std::fabs(signedArea_); }
  bool twoSided() const { return signedArea_ < 0; }
  void setArea(float area, bool twoSided) { signedArea_ = twoSided ? -area : area; }
  /// Emitted power (flux), used for power-proportional selection.
  double power() const { return double(luminance(Le)) * area() * kPi * (twoSided() ? 2.0 : 1.0); }

 private:
  float signedArea_ = 0;  // area, negative for two-sided emitters (keeps the record at 64 bytes)
};
static_assert(sizeof(Emitter) == 64);

/// How the target function scores an RGB contribution c (`target.channels`): by its Rec. 709
/// luminance (the paper's), or by its Euclidean norm |c|, the single-sample target whose error
/// summed over the three channels is least (the study's RMSE is over the channels).
enum class TargetChannels : uint8_t { Luminance, Norm };
/// f(std::integral_constant<TargetChannels, t>()) for the score t known at run time: code that
/// takes the score as a template argument (the target's loops and kernels) picks it once.
template <class F>
inline decltype(auto) withTargetChannels(TargetChannels t, F&& f) {
  using Norm = std::integral_constant<TargetChannels, TargetChannels::Norm>;
  using Luminance = std::integral_constant<TargetChannels, TargetChannels::Luminance>;
  return t == TargetChannels::Norm ? f(Norm()) : f(Luminance());
}
class Params;
/// The key `target.channels` (`luminance`, the default, or `norm`) of params.
TargetChannels targetChannels(Params& params);

/// All emitters of a scene (zero-area emissive triangles are skipped with a warning).
struct EmitterSet {
  LargeArray<Emitter> emitters;     // on huge pages: candidates read them at random
  std::vector<int32_t> ofTriangle;  // triangle index -> emitter index, or -1
  std::vector<uint32_t> triangle;   // emitter index -> triangle index
  /// Animated scenes: emitter index -> the animation that moves it, -1 for static ones (empty
  /// for a static scene).
  std::vector<int32_t> animationOf;
  /// Animated scenes: each emitter in its animation's own space, before the animation (static
  /// ones as in `emitters`), and per animation this frame's pose and the bounds of its stretch
  /// (Animation::stretchBounds): what a light structure in the meshes' own spaces needs.
  std::vector<Emitter> local;
  std::vector<Affine> animationPose;
  std::vector<float> stretchLo, stretchHi;
  size_t skippedZeroArea = 0;
  /// How every pHat over these emitters scores a contribution (the session's `target.channels`).
  TargetChannels target = TargetChannels::Luminance;
  /// The emissive triangles of the scene's current pose; an animated emissive triangle of zero
  /// area there is an InputError (ids must stay the same from frame to frame).
  explicit EmitterSet(const Scene& scene);
  /// The records of the moving emitters from the scene's current vertices (the same ids, the
  /// same emission). InputError where one's area is no longer positive.
  void refresh(const Scene& scene);
  EmitterSet() = default;
  size_t size() const { return emitters.size(); }
  bool empty() const { return emitters.empty(); }
};

/// Discrete pmf over emitters. `uniform`: 1/N each; `power`: proportional to Emitter::power().
class EmitterSelector {
 public:
  enum class Kind { Uniform, Power };
  EmitterSelector(const EmitterSet& set, Kind kind);
  /// Index drawn from the pmf with one uniform number u = k / 2^24 (Sampler::first). The pmf
  /// is the exact probability of each index under the 2^24 values of u (UniformIndex,
  /// AliasTable): `uniform` is 1/N only to within N / 2^24 where N does not divide 2^24.
  uint32_t sample(float u) const { return kind_ == Kind::Power ? alias_.sample(u) : uniform_.sample(u); }
  float pmf(uint32_t emitter) const { return kind_ == Kind::Power ? alias_.pmf(emitter) : uniform_.pmf(emitter); }
  /// sample() and pmf() for u[0..n): emitter[j], pmf[j].
  void sampleBlock(const float* u, int n, uint32_t* emitter, float* pmf) const {
    if (kind_ == Kind::Power)
      alias_.sampleBlock(u, n, emitter, pmf);
    else
      uniform_.sampleBlock(u, n, emitter, pmf);
  }
  /// pmf() of emitter[0..n): pmf[j].
  void pmfBlock(const uint32_t* emitter, int n, float* pmf) const {
    if (kind_ == Kind::Power)
      for (int j = 0; j < n; ++j) pmf[j] = alias_.pmf(emitter[j]);
    else
      uniform_.pmfBlock(emitter, n, pmf);
  }
  static Kind parse(const std::string& name);  // "uniform" | "power"; throws InputError

 private:
  Kind kind_;
  UniformIndex uniform_;
  AliasTable alias_;
};

}  // namespace restir
