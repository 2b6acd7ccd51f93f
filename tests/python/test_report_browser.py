"""Opens the tiny study's report.html in headless Chromium (Debian `chromium`, installed by
scripts/setup.sh) and checks, from the DOM the page's own JS annotates (see restir_study.report):
every <img> decoded (naturalWidth > 0), no error caught (window.onerror, unhandled rejections,
console.error), and with #selftest a click flips each viewer's image and a wheel event zooms it.
Keeps a screenshot, report_screenshot.png, beside the report.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

CHROMIUM = os.environ.get("CHROMIUM_BIN") or shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
         "--mute-audio", "--hide-scrollbars"]

pytestmark = pytest.mark.skipif(not Path(CHROMIUM).is_file(), reason=f"no Chromium at {CHROMIUM}")


def chromium(*args: str, timeout: float = 120) -> str:
    with tempfile.TemporaryDirectory(prefix="restir-chromium-") as profile:
        r = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True,
                           timeout=timeout)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def attrs(tag: str, dom: str) -> dict:
    m = re.search(rf"<{tag}\b([^>]*)>", dom)
    assert m, f"no <{tag}> in the dumped DOM"
    return dict(re.findall(r'([\w-]+)="([^"]*)"', m.group(1)))


def test_report_loads_in_chromium(tiny_study: Path):
    url = (tiny_study / "report.html").resolve().as_uri()
    dom = chromium("--virtual-time-budget=10000", "--dump-dom", url + "#selftest")
    body, root = attrs("body", dom), attrs("html", dom)
    assert "data-errors" not in root, root.get("data-errors")
    assert body.get("data-ok") == "1", body
    assert body.get("data-bad-images") == ""
    n_img = len(re.findall(r"<img\b", dom))
    assert int(body["data-images"]) == n_img > 0
    selftest = body.get("data-selftest", "").split(",")
    assert selftest and all(s == "11" for s in selftest), body.get("data-selftest")


def test_report_screenshot(tiny_study: Path):
    shot = tiny_study / "report_screenshot.png"
    shot.unlink(missing_ok=True)
    url = (tiny_study / "report.html").resolve().as_uri()
    chromium("--virtual-time-budget=10000", "--window-size=1400,2400", f"--screenshot={shot}", url)
    assert shot.is_file() and shot.stat().st_size > 10000
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
