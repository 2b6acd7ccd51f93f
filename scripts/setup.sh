#!/usr/bin/env bash
# Installs what is missing (Debian packages as root; otherwise prints the apt-get line and
# stops), makes the Python venv and builds the renderer. Safe to run again: it skips what is done.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${RESTIR_BUILD_DIR:-$ROOT/build}"
DEB_PACKAGES=(build-essential cmake ninja-build pkg-config libembree-dev libhwy-dev libtbb-dev libopenexr-dev
  libtinyobjloader-dev libtinygltf-dev libdraco-dev libmeshoptimizer-dev libstb-dev nlohmann-json3-dev libcli11-dev libfmt-dev
  libgtest-dev python3-venv python3-dev chromium chromium-driver clang-format)

missing=()
for p in "${DEB_PACKAGES[@]}" ${RESTIR_EXTRA_DEB:-}; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then
    echo "setup: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq || true
    apt-get install -y -qq --no-install-recommends "${missing[@]}"
  else
    echo "setup: missing Debian packages; run as root:"
    echo "  apt-get install -y ${missing[*]}"
    exit 1
  fi
fi

# Python venv for the study and the cross-check tests.
VENV="$ROOT/.venv"
if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  python3 -m venv "$VENV"
fi
REQ="$ROOT/python/requirements.txt"
STAMP="$VENV/.requirements.sha"
if [ -f "$REQ" ] && [ "$(sha1sum "$REQ" | cut -d' ' -f1)" != "$(cat "$STAMP" 2>/dev/null)" ]; then
  echo "setup: installing Python requirements"
  "$VENV/bin/pip" install -q --disable-pip-version-check -r "$REQ"
  "$VENV/bin/pip" install -q --disable-pip-version-check -e "$ROOT/python"
  sha1sum "$REQ" | cut -d' ' -f1 > "$STAMP"
fi

# Build (with the Python module restirlab._core, whose build tools come from the venv).
if [ ! -f "$BUILD/build.ninja" ]; then
  cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DRESTIR_PYTHON=ON \
    -DPython_EXECUTABLE="$VENV/bin/python" ${RESTIR_CMAKE_ARGS:-}
fi
cmake --build "$BUILD"

# The Python API and restir-view into the venv: scikit-build-core over the same build folder
# (nothing is compiled twice; a few seconds when the build is up to date).
"$VENV/bin/pip" install -q --disable-pip-version-check --no-build-isolation --no-deps \
  --config-settings=build-dir="$BUILD" "$ROOT"
