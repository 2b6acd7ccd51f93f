"""The C++ sources are formatted as .clang-format says (clang-format is installed by scripts/setup.sh)."""

from __future__ import annotations

import shutil
import subprocess

from conftest import ROOT


def test_cpp_sources_are_clang_formatted():
    exe = shutil.which("clang-format")
    assert exe, "clang-format not found (scripts/setup.sh installs the Debian package clang-format)"
    files = subprocess.run(["git", "ls-files", "src/*.cpp", "src/*.h", "tests/*.cpp", "tests/*.h", "fuzz/*.cpp",
                            "fuzz/*.h"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    assert files
    r = subprocess.run([exe, "--dry-run", "--Werror", *files], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, "run clang-format -i on these files:\n" + r.stderr[:4000]
