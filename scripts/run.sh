#!/usr/bin/env bash
# The README's main job: set-up, build, then the study's quick preset (report in results/quick).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
cd "$ROOT"
exec "$ROOT/.venv/bin/restir-study" --preset quick --out "$ROOT/results/quick" "$@"
