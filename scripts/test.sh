#!/usr/bin/env bash
# The README's test command: set-up, build, then every test (C++ and Python).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
BUILD="${RESTIR_BUILD_DIR:-$ROOT/build}"
echo "== C++ tests"
"$BUILD/restir_tests" --gtest_brief=1
if [ -d "$ROOT/tests/python" ] && ls "$ROOT"/tests/python/test_*.py >/dev/null 2>&1; then
  echo "== Python tests"
  RESTIR_BIN="$BUILD/restir" "$ROOT/.venv/bin/python" -m pytest -q "$ROOT/tests/python"
fi
