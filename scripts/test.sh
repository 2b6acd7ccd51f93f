#!/usr/bin/env bash
# The README's test command: set-up, build, then every test (C++ and Python), then the
# reliability checks (scripts/reliability.sh: 20 s of fuzzing per parser, the C++ tests under
# ASan+UBSan, the parallel loop under TSan with a 60-frame soak). 20-29 minutes on 2 cores
# from a fresh clone; RESTIR_SKIP_RELIABILITY=1 skips the last part.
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
if [ "${RESTIR_SKIP_RELIABILITY:-0}" != 1 ]; then
  echo "== Reliability (fuzz, ASan+UBSan, TSan)"
  RESTIR_TSAN_SOAK_FRAMES="${RESTIR_TSAN_SOAK_FRAMES:-60}" "$ROOT/scripts/reliability.sh"
fi
