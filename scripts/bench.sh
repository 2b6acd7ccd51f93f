#!/usr/bin/env bash
# docs/performance.md's figures: `restir bench` on city at 1920x1080 for every method and
# variant (M = 32, k = 8, radius 5), then the fairground scaling table (1k to 1M emitters, and
# 1k against 1M lit on the 1M scene's geometry).
# Writes results/bench/*.json and prints markdown tables (scripts/bench_table.py).
# Environment: RESTIR_BENCH_WIDTH/HEIGHT (1920x1080), RESTIR_BENCH_FRAMES (5 timed frames),
# RESTIR_BENCH_WARMUP (1), RESTIR_BENCH_STEPS ("city fairground"), RESTIR_BIN (build/restir).
# Step "compare" (not in the default steps): `restir` biased and `restir-bvh` on city with
# RESTIR_BIN_BASE (another build, e.g. an older commit's) and RESTIR_BIN, interleaved for
# RESTIR_BENCH_ROUNDS (3) rounds, so that the machine's drift hits both alike.
# Step "sources" (not in the default steps): `restir` and `restir-bvh` on city with every
# candidate source (the study's variants, and tiles), for the per-source cost table.
# Step "simd" (not in the default steps): the city methods once per SIMD target of the machine
# (RESTIR_BENCH_TARGETS, default "avx512 avx2 sse4 scalar", those `restir --version` lists),
# each pinned with RESTIR_SIMD, interleaved for RESTIR_BENCH_ROUNDS (1) rounds.
# Run on an otherwise idle machine; timings are medians of the timed frames.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${RESTIR_BIN:-$ROOT/build/restir}"
OUT="${RESTIR_BENCH_OUT:-$ROOT/results/bench}"
W="${RESTIR_BENCH_WIDTH:-1920}"
H="${RESTIR_BENCH_HEIGHT:-1080}"
FRAMES="${RESTIR_BENCH_FRAMES:-5}"
WARMUP="${RESTIR_BENCH_WARMUP:-1}"
STEPS="${RESTIR_BENCH_STEPS:-city fairground}"
[ -x "$BIN" ] || { echo "bench: $BIN not built; run scripts/setup.sh first" >&2; exit 1; }
mkdir -p "$OUT"

bench() {  # NAME SCENE METHOD [--set K=V]...
  local name="$1" scene="$2" method="$3"; shift 3
  local cmd=("$BIN" bench "$scene" --method "$method" --width "$W" --height "$H" --warmup "$WARMUP"
             --frames "$FRAMES" --quiet --set film.jitter=false "$@" --out "$OUT/$name.json")
  echo "${cmd[*]}" | tee -a "$OUT/commands.txt"
  "${cmd[@]}"
}

for step in $STEPS; do
  case "$step" in
    city)
      bench city_power city power
      bench city_ris city ris
      bench city_restir_biased city restir --set reuse.weights=biased
      bench city_restir_unbiased city restir --set reuse.weights=unbiased
      bench city_restir_pairwise city restir --set reuse.weights=pairwise
      bench city_restir-bvh_truncated city restir-bvh --set bvh.mode=truncated
      bench city_restir-bvh_defensive city restir-bvh --set bvh.mode=defensive --set reuse.weights=unbiased
      bench city_restir-bvh_visibility city restir-bvh --set bvh.mode=truncated --set bvh.boxes=visibility
      ;;
    fairground)
      for n in 1000 10000 100000 1000000; do
        bench "fairground_${n}" fairground restir-bvh --set "scene.emitters=$n"
      done
      for n in 1000 1000000; do
        bench "fairground_restir_power_${n}" fairground restir --set "scene.emitters=$n" --set candidates.source=power
        bench "fairground_restir_tiles_${n}" fairground restir --set "scene.emitters=$n" --set candidates.source=tiles
        bench "fairground_restir-bvh_tiles_${n}" fairground restir-bvh --set "scene.emitters=$n" --set bvh.fallback=tiles
      done
      # The 1M scene's geometry with 1k of its bulb triangles lit: the emitter count alone.
      bench fairground_restir_tiles_1000000_lit1000 fairground restir --set scene.emitters=1000000 \
        --set scene.lit=1000 --set candidates.source=tiles
      bench fairground_restir-bvh_tiles_1000000_lit1000 fairground restir-bvh --set scene.emitters=1000000 \
        --set scene.lit=1000 --set bvh.fallback=tiles
      ;;
    simd)
      available=" $("$BIN" --version | sed -n 's/^SIMD targets of this machine, best first: \([a-z0-9 -]*\) (.*/\1/p') "
      for round in $(seq 1 "${RESTIR_BENCH_ROUNDS:-1}"); do
        for t in ${RESTIR_BENCH_TARGETS:-avx512 avx2 sse4 scalar}; do
          case "$available" in *" $t "*) ;; *) echo "bench: SIMD target $t not on this machine, skipped" >&2; continue ;; esac
          export RESTIR_SIMD="$t"
          bench "simd_${t}_power_$round" city power
          bench "simd_${t}_ris_$round" city ris
          bench "simd_${t}_restir_biased_$round" city restir --set reuse.weights=biased
          bench "simd_${t}_restir_pairwise_$round" city restir --set reuse.weights=pairwise
          bench "simd_${t}_restir_unbiased_$round" city restir --set reuse.weights=unbiased
          bench "simd_${t}_restir-bvh_truncated_$round" city restir-bvh --set bvh.mode=truncated
          unset RESTIR_SIMD
        done
      done
      ;;
    sources)
      bench sources_restir_uniform city restir --set reuse.weights=biased
      bench sources_restir-bvh_truncated city restir-bvh --set bvh.mode=truncated
      bench sources_restir-bvh_defensive city restir-bvh --set bvh.mode=defensive --set reuse.weights=unbiased
      bench sources_restir_tiles city restir --set candidates.source=tiles --set reuse.weights=pairwise
      bench sources_restir_grid city restir --set candidates.source=grid --set reuse.weights=pairwise
      bench sources_restir_tree city restir --set candidates.source=tree --set reuse.weights=pairwise
      bench sources_restir-bvh_defensive_grid city restir-bvh --set bvh.mode=defensive --set bvh.fallback=grid --set reuse.weights=pairwise
      bench sources_restir-bvh_truncated_bsdf city restir-bvh --set bvh.mode=truncated --set candidates.bsdf=4 --set reuse.weights=pairwise
      bench sources_restir-bvh_defensive_bsdf city restir-bvh --set bvh.mode=defensive --set candidates.bsdf=4 --set reuse.weights=pairwise
      bench sources_restir-bvh_defensive_bsdf_spatial city restir-bvh --set bvh.mode=defensive --set candidates.bsdf=4 --set reuse.weights=pairwise --set reuse.temporal=false
      bench sources_restir-bvh_adaptive_bsdf_spatial city restir-bvh --set bvh.mode=adaptive --set candidates.bsdf=4 --set reuse.weights=pairwise --set reuse.temporal=false
      bench sources_restir-bvh_adaptive_bsdf_near_spatial city restir-bvh --set bvh.mode=adaptive --set candidates.bsdf=4 --set candidates.bsdf_near=4 --set reuse.weights=pairwise --set reuse.temporal=false
      ;;
    compare)
      BASE="${RESTIR_BIN_BASE:?compare: set RESTIR_BIN_BASE to the baseline restir binary}"
      [ -x "$BASE" ] || { echo "bench: $BASE is not executable" >&2; exit 1; }
      for round in $(seq 1 "${RESTIR_BENCH_ROUNDS:-3}"); do
        for side in base new; do
          bin="$BIN"; [ "$side" = base ] && bin="$BASE"
          BIN="$bin" bench "compare_${side}_restir_biased_$round" city restir --set reuse.weights=biased
          BIN="$bin" bench "compare_${side}_restir-bvh_truncated_$round" city restir-bvh --set bvh.mode=truncated
        done
      done
      ;;
    *) echo "bench: unknown step '$step' (city, fairground, simd, sources, compare)" >&2; exit 2 ;;
  esac
done
"$ROOT/.venv/bin/python" "$ROOT/scripts/bench_table.py" "$OUT"
