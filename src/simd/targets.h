// Which instruction set the SIMD kernels (simd/*_kernel.cpp) run with. One binary carries every
// target Highway compiles for this architecture (AVX-512, AVX2 and SSE4 on x86-64; NEON or SVE
// on ARM) and picks the best the CPU has when the first kernel runs. `scalar` is the renderer's
// own per-lane C++ code, the reference every target is tested against (bit for bit: the kernels
// do the scalar code's operations in its order, and no build contracts them into FMAs).
//
// The environment variable RESTIR_SIMD pins a target by name (`restir` reads it at start, the
// tests call pin()).
#pragma once
#include <string>
#include <vector>

namespace restir::simd {

/// The targets this machine can run, best first, `scalar` last (e.g. avx512 avx2 sse4 scalar).
std::vector<std::string> availableTargets();

/// The target the kernels run with now.
std::string currentTarget();

/// Runs the kernels with `name` from now on (one of availableTargets(), or `best`); throws
/// InputError naming the choices otherwise. Not to be called while kernels run.
void pin(const std::string& name);

/// pin(RESTIR_SIMD) when the variable is set and not empty; InputError where it names no
/// available target.
void pinFromEnvironment();

/// Whether `scalar` is pinned: the kernels' callers then run their scalar code.
bool scalarPinned();

}  // namespace restir::simd
