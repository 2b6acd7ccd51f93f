// The contract of an initial-candidate source: what RIS and ReSTIR (Restir<Source>) need of the
// pdf their M candidates come from. docs/extending.md walks through writing one.
//
// A candidate is a light sample y = (emitter e, barycentrics); the barycentrics are always
// uniform by area, so a source only chooses emitters, and the candidate's density in area
// measure is p(y) = pmf(e) / area(e). Candidate i of M at a shading point x:
//   1. Local l = prepare(x, scratch)            once per shading point (e.g. a BVH query);
//   2. sampleBlock(l, i0, M, u, n, e, pmf)       candidates i0 .. i0 + n - 1 from the uniform
//                                                numbers u[0..n): emitters e[j] and pmf[j];
//   3. pmf(l, e, M)                              the pmf of any emitter at l, the same value
//                                                sampleBlock returns for it.
// A source may draw candidate i from a technique that depends on i (a deterministic mixture);
// pmf() and the pmf sampleBlock returns are then the mixture's, (1/M) sum_i p_i(e), which is
// what the resampling weights of Bitterli et al. 2020 need (balance heuristic over the
// candidates' techniques).
//
// Support: emitter e can be a candidate at x exactly where pmf(prepare(x), e, M) > 0. Unbiased
// reuse weights test a neighbour's support this way (SourceSupport in restir.h), so nothing in
// the generic code knows what shape a source's support has. A source whose pmf is positive for
// every emitter that can light the point says so (fullSupport()), and the test is skipped: the
// target p̂ is zero wherever such a pmf is.
#pragma once
#include <concepts>
#include <cstdint>
#include <span>

#include <nlohmann/json.hpp>

#include "core/rng.h"
#include "render/gbuffer.h"

namespace restir {

/// The most candidates one sampleBlock call draws.
constexpr int kMaxSampleBlock = 64;

/// What every candidate source provides. Required:
/// - `Local`: the per-point state made by prepare (it may point into the Scratch: valid until
///   the next prepare with that Scratch);
/// - `Scratch`: per-thread working memory, default-constructible (one per worker thread);
/// - `Local prepare(const SurfacePoint& x, Scratch&) const`, x a valid surface point;
/// - `void sampleBlock(const Local&, uint32_t i0, uint32_t M, const float* u, int n,
///   uint32_t* emitter, float* pmf) const`: the emitters and pmfs of candidates i0 .. i0+n-1
///   of M (n <= kMaxSampleBlock), a function of (Local, i, M, u[j]) only;
/// - `float pmf(const Local&, uint32_t e, uint32_t M) const`: the exact pmf of emitter e, the
///   pmfs of all emitters summing to 1.
/// Optional (detected, with these defaults):
/// - `bool fullSupport() const` (default false): pmf > 0 for every emitter that can light the
///   point (a positive unshadowed contribution from some point of it), so that unbiased reuse
///   can skip the support test: where the pmf is zero the target is zero too;
/// - `void recordPoint(const Local&, Scratch&) const`: called once per shading point of the
///   candidate stage, for statistics (kept in the Scratch);
/// - `nlohmann::json stats(std::span<const Scratch* const>) const` (default: none): entries
///   for the run JSON, from every thread's Scratch;
/// - `void sampleBlockWords(const Local&, uint32_t i0, uint32_t M, const uint64_t* words, int n,
///   uint32_t* emitter, float* pmf) const`: sampleBlock from 64 random bits per candidate, for
///   sources whose draw needs more than a float's 24 (a tree descent); the candidate loop then
///   calls it instead of sampleBlock;
/// - `bool reaches(const Local&, uint32_t e, uint32_t M) const` (default: pmf > 0): the support
///   test, where the source can answer it faster than pmf();
/// - `bool surelyReaches(const SurfacePoint& x, uint32_t e) const` (default: false): true only
///   where reaches(prepare(x), e, M) is true for every M, answered without a preparation (a
///   box test); false says nothing, and the support test then prepares x;
/// - `void beginFrame(FrameKey)`: called once before each frame's candidates, for sources with
///   per-frame state (light tiles), its randomness from the frame key alone;
/// - `bool nearEmitter(const Local&, const SurfacePoint& x, float kappa) const` (default: true):
///   whether an emitter the source holds for x lies within kappa times its bounding radius of
///   x, a function of x alone; with `candidates.bsdf_near` the BSDF candidates are drawn only
///   there (restir.h);
/// - `float fallbackShare(const Local&) const` (default: 1): the share of a point's candidates
///   that come from a technique over all the emitters rather than from a short list near x (the
///   BVH source: s(x), 1 where R(x) is empty), a function of x alone; with
///   `reuse.passes_share` the spatial passes after the first run only where it is that high;
/// - `bool stratified() const` (default false): the source stratifies its draws
///   (`candidates.stratify`, which it reads from its keys): candidate i's pmf may then depend on
///   i, their mixture being pmf() exactly (see above); Restir refuses the key for a source
///   without it;
/// - `void update()`: the emitters moved (an animated scene; the EmitterSet the source was made
///   with holds their new records): follow them (a refit, a two-level move). Without it,
///   Restir::sceneChanged makes the source anew from its keys.
template <class S>
concept CandidateSource = std::move_constructible<S> && std::default_initializable<typename S::Scratch> &&
    requires(const S& s, const SurfacePoint& x, typename S::Scratch& scratch, const typename S::Local& l, uint32_t i0,
             uint32_t M, const float* u, int n, uint32_t* emitter, float* pmf) {
  { s.prepare(x, scratch) } -> std::same_as<typename S::Local>;
  s.sampleBlock(l, i0, M, u, n, emitter, pmf);
  { s.pmf(l, i0, M) } -> std::same_as<float>;
};

/// The optional members, with their defaults.
template <CandidateSource S>
bool hasFullSupport(const S& s) {
  if constexpr (requires {
                  { s.fullSupport() } -> std::same_as<bool>;
                })
    return s.fullSupport();
  else
    return false;
}

template <CandidateSource S>
void recordPoint(const S& s, const typename S::Local& l, typename S::Scratch& scratch) {
  if constexpr (requires { s.recordPoint(l, scratch); }) s.recordPoint(l, scratch);
}

/// For sampleBlock of a source that draws from words: a word from each 24-bit uniform number
/// u[j], j < n (hashed, so that every bit varies; the draw then has 24 bits of randomness).
inline void wordsOfUniforms(const float* u, int n, uint64_t* words) {
  for (int j = 0; j < n; ++j) words[j] = mix64(uint64_t(double(u[j]) * 0x1p24));
}

/// Does the source draw from 64-bit words (sampleBlockWords)?
template <class S>
constexpr bool kDrawsWords = requires(const S& s, const typename S::Local& l, const uint64_t* w, uint32_t* e,
                                      float* p) {
  s.sampleBlockWords(l, 0u, 1u, w, 1, e, p);
};

template <CandidateSource S>
bool sourceStratified(const S& s) {
  if constexpr (requires {
                  { s.stratified() } -> std::same_as<bool>;
                })
    return s.stratified();
  else
    return false;
}

template <CandidateSource S>
void sourceBeginFrame(S& s, FrameKey frame) {
  if constexpr (requires { s.beginFrame(frame); }) s.beginFrame(frame);
}

template <CandidateSource S>
bool sourceReaches(const S& s, const typename S::Local& l, uint32_t e, uint32_t M) {
  if constexpr (requires {
                  { s.reaches(l, e, M) } -> std::same_as<bool>;
                })
    return s.reaches(l, e, M);
  else
    return s.pmf(l, e, M) > 0;
}

template <CandidateSource S>
bool sourceSurelyReaches(const S& s, const SurfacePoint& x, uint32_t e) {
  if constexpr (requires {
                  { s.surelyReaches(x, e) } -> std::same_as<bool>;
                })
    return s.surelyReaches(x, e);
  else
    return false;
}

template <CandidateSource S>
bool sourceNearEmitter(const S& s, const typename S::Local& l, const SurfacePoint& x, float kappa) {
  if constexpr (requires {
                  { s.nearEmitter(l, x, kappa) } -> std::same_as<bool>;
                })
    return s.nearEmitter(l, x, kappa);
  else
    return true;
}

template <CandidateSource S>
float sourceFallbackShare(const S& s, const typename S::Local& l) {
  if constexpr (requires {
                  { s.fallbackShare(l) } -> std::same_as<float>;
                })
    return s.fallbackShare(l);
  else
    return 1.0f;
}

/// The table of pmf(l, e, M) by emitter e < n, where the source has one (`const float* pmfs(l,
/// M, n)`, null where it does not apply), readable to n rounded up to 16 entries (zeros past n);
/// null where it has none: then ask pmf() for the emitters needed.
template <CandidateSource S>
const float* sourcePmfTable(const S& s, const typename S::Local& l, uint32_t M, uint32_t n) {
  if constexpr (requires {
                  { s.pmfs(l, M, n) } -> std::same_as<const float*>;
                })
    return s.pmfs(l, M, n);
  else
    return nullptr;
}

template <CandidateSource S>
nlohmann::json sourceStats(const S& s, std::span<const typename S::Scratch* const> scratches) {
  if constexpr (requires {
                  { s.stats(scratches) } -> std::convertible_to<nlohmann::json>;
                })
    return s.stats(scratches);
  else
    return nlohmann::json::object();
}

}  // namespace restir
