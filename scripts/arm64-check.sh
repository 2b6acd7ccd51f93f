#!/usr/bin/env bash
# Builds ReSTIR Lab for 64-bit ARM Linux (Debian's aarch64 cross compiler and the arm64 libraries
# of Debian multiarch) and runs, under QEMU's user-mode emulation, the tests of the SIMD kernels
# (NEON against the scalar code, whole images included), the samplers, the ray tracer and reuse
# in lanes, with Embree on one thread (with more, its scene build hangs under QEMU user mode).
# A portability check, not a benchmark (emulated timings mean nothing); not part of CI.
# Needs root: it adds the arm64 architecture and installs packages.
# Usage: scripts/arm64-check.sh   (build folder: $RESTIR_ARM_BUILD_DIR, default build-arm64)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${RESTIR_ARM_BUILD_DIR:-$ROOT/build-arm64}"
if [ "$(id -u)" -ne 0 ]; then
  echo "arm64-check: needs root (dpkg --add-architecture arm64, apt-get install)" >&2
  exit 1
fi

# 1. The cross compiler, QEMU and the arm64 libraries (what scripts/setup.sh installs for amd64).
dpkg --print-foreign-architectures | grep -qx arm64 || dpkg --add-architecture arm64
apt-get update -qq
apt-get install -y -qq --no-install-recommends g++-aarch64-linux-gnu qemu-user ninja-build cmake \
  libembree-dev:arm64 libhwy-dev:arm64 libtbb-dev:arm64 libtinyobjloader-dev:arm64 libtinygltf-dev:arm64 \
  libdraco-dev:arm64 libmeshoptimizer-dev:arm64 libstb-dev:arm64 libfmt-dev:arm64 libgtest-dev:arm64 \
  libimath-dev:arm64 zlib1g-dev:arm64 libopenexr-3-1-30:arm64 nlohmann-json3-dev libcli11-dev
# libopenexr-dev cannot be installed for two architectures at once: its arm64 CMake files are
# unpacked into the build folder, their library links pointing at the installed arm64 libraries.
EXR="$BUILD/openexr-arm64"
if [ ! -f "$EXR/usr/lib/aarch64-linux-gnu/cmake/OpenEXR/OpenEXRConfig.cmake" ]; then
  mkdir -p "$EXR"
  (cd "$EXR" && apt-get download libopenexr-dev:arm64 2>/dev/null && dpkg -x libopenexr-dev_*_arm64.deb .)
  for f in /usr/lib/aarch64-linux-gnu/lib{OpenEXR,Iex,IlmThread}*; do ln -sf "$f" "$EXR/usr/lib/aarch64-linux-gnu/"; done
fi

# 2. The build: the release configuration, its kernels compiled for NEON (CMakeLists.txt).
if [ ! -f "$BUILD/build.ninja" ]; then
  cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_TOOLCHAIN_FILE="$ROOT/cmake/aarch64-linux-gnu.cmake" \
    -DOpenEXR_DIR="$EXR/usr/lib/aarch64-linux-gnu/cmake/OpenEXR"
fi
cmake --build "$BUILD" --target restir restir_tests

# 3. The tests (every SIMD target the emulated CPU has against scalar; about 2 minutes).
RESTIR_EMBREE_CONFIG=threads=1 qemu-aarch64 -L /usr/aarch64-linux-gnu "$BUILD/restir_tests" --gtest_brief=1 \
  --gtest_filter='Simd.*:Reservoir.*:Target.*:Reuse.*:Rng.*:Sampling.*:RayTracer.*:Candidates.*:Analytic.*:Restir.LanesGiveTheSameImage'
