#!/usr/bin/env bash
# Are two builds' images bit-identical? Renders the same small set of runs (every method and
# reuse variant, five scenes, a moving camera so that reprojection is exercised) with both
# binaries and compares the EXR files byte for byte. Used to check that an optimisation keeps
# the images: build the old commit into one folder and the new one into another, then
#   scripts/compare_builds.sh OLD/restir NEW/restir
# Exit status 0 when every image is identical, 1 otherwise. Environment: RESTIR_COMPARE_OUT
# (a scratch folder, default a new temporary one).
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 OLD_RESTIR NEW_RESTIR" >&2; exit 2; }
OUT="${RESTIR_COMPARE_OUT:-$(mktemp -d)}"
runs=(
  "rb city --method restir --set reuse.weights=biased"
  "ru city --method restir --set reuse.weights=unbiased"
  "rp mess --method restir --set reuse.weights=pairwise"
  "rt city --method restir --set reuse.spatial=false"
  "rv cornell --method restir --set reuse.visibility=true --set reuse.weights=unbiased"
  "bt city --method restir-bvh"
  "bd mess --method restir-bvh --set bvh.mode=defensive --set reuse.weights=unbiased"
  "bv city --method restir-bvh --set bvh.boxes=visibility"
  "ff fairground --method restir-bvh --set scene.emitters=5000"
  "ris monkey --method ris"
  "pw atrium --method power"
  "ba city --method restir-bvh --set bvh.mode=adaptive --set reuse.weights=pairwise"
  "bb atrium --method restir-bvh --set bvh.mode=adaptive --set candidates.bsdf=4 --set candidates.bsdf_near=4 --set reuse.weights=pairwise --set reuse.temporal=false"
  "tr mess --method restir --set candidates.source=tree --set reuse.weights=pairwise"
  "gr fairground --method restir --set candidates.source=grid --set reuse.weights=pairwise"
  "bw mess --method restir-bvh --set bvh.mode=adaptive --set bvh.weighting=bound"
  "fg city --method restir-bvh --set bvh.mode=adaptive --set bvh.fallback=grid --set reuse.weights=pairwise"
  "fp mess --method restir-bvh --set bvh.mode=defensive --set bvh.fallback=power --set reuse.weights=pairwise"
  "ft city --method restir-bvh --set bvh.mode=adaptive --set bvh.fallback=tree --set reuse.weights=pairwise"
  "fd mess --method restir-bvh --set bvh.mode=defensive --set bvh.fallback=tree --set tree.cut=0"
  "fl fairground --method restir-bvh --set bvh.mode=adaptive --set bvh.fallback=tiles --set scene.emitters=5000"
  "bm monkey --method restir-bvh --set bvh.mode=adaptive --set candidates.bsdf=4 --set candidates.bsdf_near=4 --set reuse.weights=pairwise"
  "bs monkey --method restir-bvh --set bvh.mode=defensive --set bvh.fallback=power --set reuse.weights=unbiased"
  "bo atrium --method restir-bvh --set bvh.mode=adaptive --set candidates.bsdf=4 --set candidates.bsdf_reuse=own"
)
status=0
for run in "${runs[@]}"; do
  read -r name args <<<"$run"
  for side in old new; do
    bin="$1"; [ "$side" = new ] && bin="$2"
    mkdir -p "$OUT/$side"
    # shellcheck disable=SC2086
    "$bin" render $args --width 480 --height 270 --frames 3 --quiet --set camera.orbit=0.2 \
      --out "$OUT/$side/$name.exr" >/dev/null
  done
  if cmp -s "$OUT/old/$name.exr" "$OUT/new/$name.exr"; then
    echo "$name: identical"
  else
    echo "$name: DIFFERENT"
    status=1
  fi
done
exit $status
