#!/usr/bin/env bash
# Reliability checks (issue "Reliability: bad input, sanitizers, fuzzing, long runs"):
#   fuzz  libFuzzer targets fuzz/fuzz_{scene_json,obj,gltf}.cpp, built with clang in build-fuzz
#         (-DRESTIR_FUZZ=ON: ASan + UBSan + coverage), each run RESTIR_FUZZ_SECONDS (default 20)
#         with libFuzzer seed RESTIR_FUZZ_SEED (default 1, so that a run explores the same inputs
#         on every machine, a slower one a prefix of them; 0 = a random seed, for exploring)
#         from the committed seeds in fuzz/corpus/<target>/; any crash, sanitizer report, leak,
#         timeout or non-InputError exception fails. Reproducers land in build-fuzz/artifacts/.
#   asan  the whole C++ test binary under AddressSanitizer + UndefinedBehaviorSanitizer (UB halts),
#         filter RESTIR_ASAN_FILTER. It is built in build-fuzz too (clang, the same ASan+UBSan
#         flags plus coverage), so that one sanitizer build serves both steps: clang builds it
#         in about a third of the time GCC takes with -DRESTIR_SANITIZE=ON (482 s here).
#         RESTIR_ASAN_GCC=1 uses a GCC build in build-asan (-DRESTIR_SANITIZE=ON) instead.
#   tsan  build-tsan (clang, -DRESTIR_TSAN=ON, RelWithDebInfo): the tests that drive the parallel
#         loop under ThreadSanitizer (filter RESTIR_TSAN_FILTER); fuzz/tsan.supp silences TBB's own
#         internals only. Clang builds it in 207 s and runs the tests in 71 s where GCC took 261 s
#         and 166 s (AMD EPYC, 2 cores); RESTIR_TSAN_GCC=1 uses GCC in build-tsan-gcc
#         instead. LeakSanitizer (asan, fuzz) uses fuzz/lsan.supp, also TBB internals only.
# Steps: RESTIR_RELIABILITY_STEPS (default "fuzz asan tsan"). Installs clang and the clang
# runtime (libFuzzer) as root like scripts/setup.sh; otherwise prints the apt-get line and stops.
# Needs the packages of scripts/setup.sh (it does not run it).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
STEPS="${RESTIR_RELIABILITY_STEPS:-fuzz asan tsan}"
FUZZ_SECONDS="${RESTIR_FUZZ_SECONDS:-20}"
FUZZ_SEED="${RESTIR_FUZZ_SEED:-1}"
# Everything but the slowest statistical (Unbiased.*) tests would be "-Unbiased.*"; by default
# the whole binary runs (see the report in the commit that added this script for timings).
ASAN_FILTER="${RESTIR_ASAN_FILTER:-*}"
# The unbiasedness harness under the sanitizers (tests/unbiased_harness.h runsScale): a tenth
# of its runs and reference samples (at least 16 runs and 64 samples), and no statistical
# assertions (the normal test run's job): the sanitizers need the code paths, not the numbers.
RUNS_SCALE="${RESTIR_TEST_RUNS_SCALE:-0.1}"
# Soak.RestirBvhLongRun's frames under ASan (2,000 in the normal run): LeakSanitizer finds a
# leak at exit however few frames leaked, and the per-frame code is the same in each frame.
ASAN_SOAK_FRAMES="${RESTIR_ASAN_SOAK_FRAMES:-400}"
# Restir.NoNonFiniteOver200Frames is left out: it runs the methods of
# Restir.SameImageWithAnyThreadsAndTiles for 200 frames instead of 3, for numbers, not races.
TSAN_FILTER="${RESTIR_TSAN_FILTER:-Cli.*:Restir.*:Analytic.*:Soak.RestirBvhLongRun:-Restir.NoNonFiniteOver200Frames}"
FUZZ_TARGETS=(fuzz_scene_json fuzz_obj fuzz_gltf)

DEB_PACKAGES=(cmake ninja-build clang libclang-rt-14-dev)
missing=()
for p in "${DEB_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then
    echo "reliability: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq || true
    apt-get install -y -qq --no-install-recommends "${missing[@]}"
  else
    echo "reliability: missing Debian packages; run as root:"
    echo "  apt-get install -y ${missing[*]}"
    exit 1
  fi
fi

now() { date +%s; }
T_ALL=$(now)
declare -a SUMMARY=()
step_done() { SUMMARY+=("$1: $2 ($(( $(now) - $3 )) s)"); echo "== reliability: $1 $2 in $(( $(now) - $3 )) s"; }

configure() {  # DIR ARGS...
  local dir="$1"; shift
  if [ ! -f "$dir/build.ninja" ]; then cmake -S "$ROOT" -B "$dir" -G Ninja "$@" >/dev/null; fi
}

# The sanitizer builds are unity builds (CMAKE_UNITY_BUILD: a few sources compiled as one, the
# SIMD kernels apart), which cuts their compile time by a third to a half (2 cores of an AMD
# EPYC Zen 3: tsan 249 to 132 s, fuzz and asan together about 370 to 255-268 s); the Release
# build in build/ compiles each file alone, so a missing include still fails there.
UNITY=(-DCMAKE_UNITY_BUILD=ON)

configure_fuzz() {
  configure build-fuzz -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRESTIR_FUZZ=ON "${UNITY[@]}"
}

run_fuzz() {
  local t0; t0=$(now)
  echo "== reliability: fuzz (clang, ASan+UBSan+libFuzzer, ${FUZZ_SECONDS} s per target)"
  configure_fuzz || return 1
  cmake --build build-fuzz --target "${FUZZ_TARGETS[@]}" || return 1
  step_done "fuzz build" ok "$t0"
  local failed=0
  for t in "${FUZZ_TARGETS[@]}"; do
    local t1; t1=$(now)
    local work="build-fuzz/corpus/$t" art="build-fuzz/artifacts/$t"
    mkdir -p "$work" "$art"
    local log="build-fuzz/$t.log"
    echo "-- $t: build-fuzz/$t -max_total_time=$FUZZ_SECONDS -seed=$FUZZ_SEED (log $log)"
    # The first corpus directory receives new inputs; the committed seeds are only read.
    if ASAN_OPTIONS="detect_leaks=1:allocator_may_return_null=0" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
       LSAN_OPTIONS="suppressions=$ROOT/fuzz/lsan.supp" "build-fuzz/$t" -max_total_time="$FUZZ_SECONDS" -seed="$FUZZ_SEED" -max_len=65536 -rss_limit_mb=2048 -timeout=25 \
         -print_final_stats=1 -artifact_prefix="$art/" "$work" "fuzz/corpus/$t" >"$log" 2>&1 \
       && [ -z "$(ls -A "$art")" ]; then
      step_done "fuzz $t" "ok, $(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' || echo ?) runs" "$t1"
    else
      failed=1
      tail -n 60 "$log"
      echo "reliability: $t FAILED; reproducers:"; ls -l "$art"
      step_done "fuzz $t" FAILED "$t1"
    fi
  done
  return $failed
}

run_asan() {
  local t0; t0=$(now)
  local dir=build-fuzz
  if [ "${RESTIR_ASAN_GCC:-0}" = 1 ]; then
    dir=build-asan
    configure build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRESTIR_SANITIZE=ON "${UNITY[@]}" || return 1
  else
    configure_fuzz || return 1
  fi
  echo "== reliability: asan ($dir, ASan+UBSan, filter '$ASAN_FILTER', harness runs x $RUNS_SCALE, soak $ASAN_SOAK_FRAMES frames)"
  # The build runs the test binary once (gtest_discover_tests lists its tests): under the same
  # TBB-only leak suppressions as the test run.
  LSAN_OPTIONS="suppressions=$ROOT/fuzz/lsan.supp" cmake --build "$dir" --target restir restir_tests || return 1
  step_done "asan build" ok "$t0"
  local t1; t1=$(now)
  if RESTIR_TEST_RUNS_SCALE="$RUNS_SCALE" RESTIR_SOAK_FRAMES="$ASAN_SOAK_FRAMES" ASAN_OPTIONS="detect_leaks=1:abort_on_error=0" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
     LSAN_OPTIONS="suppressions=$ROOT/fuzz/lsan.supp" "$dir/restir_tests" --gtest_brief=1 --gtest_filter="$ASAN_FILTER"; then
    step_done "asan tests" ok "$t1"
  else
    step_done "asan tests" FAILED "$t1"; return 1
  fi
}

run_tsan() {
  local t0; t0=$(now)
  local dir=build-tsan compiler=(-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++)
  if [ "${RESTIR_TSAN_GCC:-0}" = 1 ]; then dir=build-tsan-gcc compiler=(); fi
  # A build-tsan from before the switch to clang is GCC's: configure it anew.
  if [ "$dir" = build-tsan ] && [ -f build-tsan/CMakeCache.txt ] && ! grep -q '^CMAKE_CXX_COMPILER:.*clang' build-tsan/CMakeCache.txt; then
    rm -rf build-tsan
  fi
  echo "== reliability: tsan ($dir, -DRESTIR_TSAN=ON, filter '$TSAN_FILTER', suppressions fuzz/tsan.supp)"
  configure "$dir" "${compiler[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRESTIR_TSAN=ON "${UNITY[@]}" || return 1
  cmake --build "$dir" --target restir restir_tests || return 1
  step_done "tsan build" ok "$t0"
  local t1; t1=$(now)
  # setarch -R: ThreadSanitizer's fixed shadow layout fails under high ASLR entropy on newer kernels.
  local norandom=(); if setarch "$(uname -m)" -R true 2>/dev/null; then norandom=(setarch "$(uname -m)" -R); fi
  # The soak runs 200 frames here (TSan is 5-15x slower); the race-prone code is per frame.
  if TSAN_OPTIONS="suppressions=$ROOT/fuzz/tsan.supp:halt_on_error=1:second_deadlock_stack=1:history_size=4" \
     RESTIR_TEST_RUNS_SCALE="$RUNS_SCALE" RESTIR_SOAK_FRAMES="${RESTIR_TSAN_SOAK_FRAMES:-200}" "${norandom[@]}" "$dir/restir_tests" --gtest_brief=1 --gtest_filter="$TSAN_FILTER"; then
    step_done "tsan tests" ok "$t1"
  else
    step_done "tsan tests" FAILED "$t1"; return 1
  fi
}

status=0
for s in $STEPS; do
  case "$s" in
    fuzz) run_fuzz || status=1 ;;
    asan) run_asan || status=1 ;;
    tsan) run_tsan || status=1 ;;
    *) echo "reliability: unknown step '$s' (fuzz, asan, tsan)"; exit 2 ;;
  esac
done
echo "== reliability summary ($(( $(now) - T_ALL )) s):"
printf '  %s\n' "${SUMMARY[@]}"
[ "$status" -eq 0 ] && echo "reliability: all passed" || echo "reliability: FAILURES"
exit "$status"
