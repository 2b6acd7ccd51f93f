#!/usr/bin/env python3
"""What the live viewer costs: the frame time of a method rendered by the Python API alone against
the same renderer inside restir-view with the page open in headless Chromium (which polls, decodes
and shows every frame), alternated in rounds on one machine; and the frames per second the page
shows. Writes a JSON (and, with --screenshot, a picture of the split view).

    .venv/bin/python scripts/bench_viewer.py --scene city --out out/bench_viewer.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import time
from pathlib import Path

import restirlab
from restirlab import viewer as rv


def api_alone(scene, method: str, keys: dict, frames: int, warmup: int) -> dict:
    r = restirlab.Renderer(scene, method, keys=keys)
    r.render(warmup)
    t0 = time.perf_counter()
    ms = [r.render(1)["ms"] for _ in range(frames)]
    wall = time.perf_counter() - t0
    return {"median_ms": statistics.median(ms), "fps": frames / wall}


def browser(chromium: str, driver: str):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1300,1000"):
        opts.add_argument(flag)
    return webdriver.Chrome(service=Service(driver), options=opts)


def body(d, name: str) -> str:
    from selenium.webdriver.common.by import By
    return d.find_element(By.TAG_NAME, "body").get_attribute("data-" + name) or ""


def with_page(scene, method: str, keys: dict, frames: int, warmup: int, d, display_fps: float) -> dict:
    viewer = rv.Viewer(scene, [rv.View(method, keys), rv.View(method, keys)], Path("out/view"))
    viewer.split = False
    viewer.display_fps = display_fps
    with rv.running(viewer) as url:
        d.get(url)
        v = viewer.views[0]
        while len(v.times) < warmup or not body(d, "frames0"):
            time.sleep(0.01)
        shown0, n0, t0 = int(body(d, "shown0") or 0), len(v.times), time.perf_counter()
        while len(v.times) < n0 + frames:
            time.sleep(0.01)
        wall = time.perf_counter() - t0
        shown = int(body(d, "shown0") or 0) - shown0
        ms = v.times[n0:n0 + frames]
        return {"median_ms": statistics.median(ms), "fps": frames / wall, "page_fps": shown / wall}


def screenshot(scene, left: tuple, right: tuple, path: Path, d) -> None:
    from selenium.webdriver.support.ui import Select
    from selenium.webdriver.common.by import By
    viewer = rv.Viewer(scene, [rv.View(*left), rv.View(*right)], Path("out/view"))
    viewer.split = True
    with rv.running(viewer) as url:
        d.get(url)
        viewer.compute_reference(64)
        Select(d.find_element(By.ID, "overlay")).select_by_value("none")
        while int(body(d, "accumulated1") or 0) < 30 or body(d, "reference") != "1":
            time.sleep(0.05)
        path.parent.mkdir(parents=True, exist_ok=True)
        d.save_screenshot(str(path))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="city")
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=270)
    ap.add_argument("--method", default="restir")
    ap.add_argument("--frames", type=int, default=40, help="timed frames per round")
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3, help="rounds of (API alone, with the page)")
    ap.add_argument("--display-fps", type=float, default=10, help="the page display cap, as restir-view --display-fps (default 10, as there; 0: every frame)")
    ap.add_argument("--out", default="out/bench_viewer.json")
    ap.add_argument("--screenshot", help="PNG of the split view (restir | restir-bvh defensive) with a reference")
    a = ap.parse_args()
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    driver = shutil.which("chromedriver") or "/usr/bin/chromedriver"
    scene = restirlab.Scene(a.scene, width=a.width, height=a.height)
    d = browser(chromium, driver)
    try:
        rounds = []
        for i in range(a.rounds):
            alone = api_alone(scene, a.method, {}, a.frames, a.warmup)
            page = with_page(scene, a.method, {}, a.frames, a.warmup, d, a.display_fps)
            rounds.append({"api": alone, "viewer": page})
            print(f"round {i + 1}: API {alone['median_ms']:.1f} ms, with the page {page['median_ms']:.1f} ms, "
                  f"page shows {page['page_fps']:.1f} fps", file=sys.stderr)
        if a.screenshot:
            screenshot(scene, ("restir", {}), ("restir-bvh", {"bvh.mode": "defensive"}), Path(a.screenshot), d)
    finally:
        d.quit()
    api_ms = statistics.median(r["api"]["median_ms"] for r in rounds)
    view_ms = statistics.median(r["viewer"]["median_ms"] for r in rounds)
    result = {"scene": a.scene, "width": a.width, "height": a.height, "method": a.method, "simd": restirlab.simd_target(),
              "cpus": os.cpu_count(), "display_fps": a.display_fps, "rounds": rounds, "api_median_ms": api_ms, "viewer_median_ms": view_ms,
              # Per round (its two halves ran back to back), then the median: robust to a shared
              # machine's drift between rounds.
              "overhead_ratio": statistics.median(r["viewer"]["median_ms"] / r["api"]["median_ms"] for r in rounds),
              "page_fps": statistics.median(r["viewer"]["page_fps"] for r in rounds)}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "rounds"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
