"""Shared fixture of the study tests: one tiny-preset study on two scenes, run once per session.

Results go to $RESTIR_STUDY_TEST_OUT, else <repo>/results/pytest-tiny (study/ and refcache/), and
stay there as artifacts (report.html, report_screenshot.png from the browser test).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY_SCENES = ("mess", "monkey")


def restir_bin() -> Path:
    return Path(os.environ.get("RESTIR_BIN") or ROOT / "build" / "restir").resolve()


def study_args(out: Path, *extra: str) -> list[str]:
    return ["--preset", "tiny", "--scenes", ",".join(TINY_SCENES), "--out", str(out), "--restir", str(restir_bin()),
            "--no-progress", *extra]


# The shared study renders every run with two seeds (1 and 2).
SEEDS = ("--seeds", "2")


@pytest.fixture(scope="session")
def tiny_study() -> Path:
    """Runs the tiny study from scratch (its old output and reference cache removed); returns its out dir."""
    if not restir_bin().is_file():
        pytest.skip(f"renderer binary not found: {restir_bin()} (set RESTIR_BIN)")
    from restir_study import cli

    base = Path(os.environ.get("RESTIR_STUDY_TEST_OUT") or ROOT / "results" / "pytest-tiny")
    shutil.rmtree(base, ignore_errors=True)
    out = base / "study"
    assert cli.main(study_args(out, *SEEDS)) == 0
    return out


def read_stats(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())["stats"]
