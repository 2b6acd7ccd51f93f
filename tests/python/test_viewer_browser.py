"""restir-view in a real browser: headless Chromium driven by Selenium (Debian's chromium and
chromium-driver) opens the page, waits for frames, moves the camera with mouse (drag, shift-drag,
wheel) and key events, switches the method, turns on the split view, computes a reference and
shows the error, saves an image, and checks each effect on the page and in the server (frames advance, the image changes
after a move and settles after it, the saved EXR is what the API renders for the same cameras,
bit for bit). Keeps a screenshot, viewer_screenshot.png, in results/pytest-viewer.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT

restirlab = pytest.importorskip("restirlab", reason="restirlab not installed (scripts/setup.sh installs it)")
webdriver = pytest.importorskip("selenium.webdriver", reason="selenium not installed")
from restir_study.exr import read_exr  # noqa: E402
from restirlab import viewer as rv  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.actions.wheel_input import ScrollOrigin  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

CHROMIUM = os.environ.get("CHROMIUM_BIN") or shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = os.environ.get("CHROMEDRIVER_BIN") or shutil.which("chromedriver") or "/usr/bin/chromedriver"
pytestmark = pytest.mark.skipif(not (Path(CHROMIUM).is_file() and Path(DRIVER).is_file()),
                                reason=f"no Chromium at {CHROMIUM} or chromedriver at {DRIVER}")
W, H = 160, 90


@pytest.fixture()
def served(tmp_path):
    scene = restirlab.Scene("cornell", width=W, height=H)
    viewer = rv.Viewer(scene, [rv.View("restir", {}), rv.View("power", {})], tmp_path / "saved")
    viewer.split = False
    with rv.running(viewer) as url:
        yield viewer, url


@pytest.fixture()
def browser():
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,900",
                 "--disable-extensions", "--no-first-run"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()


def data(driver, name: str) -> str:
    return driver.find_element(By.TAG_NAME, "body").get_attribute("data-" + name) or ""


def num(driver, name: str) -> float:
    """A numeric data- attribute, -1 until the page has set it."""
    v = data(driver, name)
    return float(v) if v else -1


def wait(driver, cond, what: str, timeout: float = 60):
    WebDriverWait(driver, timeout, poll_frequency=0.05).until(lambda d: cond(), message=what)


def settled(viewer, i: int, frames: int):
    """The view's accumulated image once it holds `frames` frames of the current camera."""
    v = viewer.views[i]
    with viewer.lock:
        viewer.lock.wait_for(lambda: v.cam_version == viewer.cam_version and v.report is not None
                             and v.report["accumulated"] >= frames, 60)
        assert v.report["accumulated"] >= frames, "the view did not accumulate"
    return viewer.call(lambda: v.renderer.accumulated()).astype(np.float64)


def rms(a, b) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_viewer_in_chromium(served, browser):
    viewer, url = served
    d = browser
    d.get(url)
    stage = d.find_element(By.ID, "stage")

    # Frames arrive and the counter advances.
    wait(d, lambda: num(d, "frames0") >= 3, "first frames")
    n = num(d, "frames0")
    wait(d, lambda: num(d, "frames0") > n + 3, "the frame counter advances")
    img = d.find_element(By.ID, "frame0")
    wait(d, lambda: d.execute_script("return arguments[0].width", img) == W, "the image is the view's size")
    assert "ms" in d.find_element(By.ID, "label0").text

    # A mouse drag orbits: the camera changes, the image changes, and settles as it accumulates.
    before = settled(viewer, 0, 16)
    version = viewer.cam_version
    ActionChains(d).move_to_element(stage).click_and_hold().move_by_offset(80, 10).release().perform()
    wait(d, lambda: num(d, "camera") > version, "the drag moves the camera")
    # The drag's moves have all arrived once the camera has kept still for half a second.
    last = (viewer.cam_version, time.monotonic())
    while time.monotonic() - last[1] < 0.5:
        time.sleep(0.05)
        if viewer.cam_version != last[0]:
            last = (viewer.cam_version, time.monotonic())
    a8 = settled(viewer, 0, 8)
    a32 = settled(viewer, 0, 32)
    assert viewer.cam_version == last[0]
    assert rms(a8, a32) < rms(before, a8) / 3, (rms(a8, a32), rms(before, a8))

    # Shift-drag pans (the target moves), the wheel zooms (the distance changes).
    target, distance, version = list(viewer.cam.target), viewer.cam.distance, viewer.cam_version
    ActionChains(d).key_down(Keys.SHIFT).move_to_element(stage).click_and_hold().move_by_offset(40, 0).release() \
        .key_up(Keys.SHIFT).perform()
    wait(d, lambda: np.linalg.norm(np.array(viewer.cam.target) - target) > 0, "shift-drag pans")
    ActionChains(d).scroll_from_origin(ScrollOrigin.from_element(stage), 0, 300).perform()
    wait(d, lambda: viewer.cam.distance > distance, "the wheel zooms out")
    assert viewer.cam_version > version

    # WASD flies: forward moves the camera.
    pos = list(viewer.cam.position())
    version = viewer.cam_version
    stage.send_keys("www")
    wait(d, lambda: num(d, "camera") > version, "W moves the camera")
    assert np.linalg.norm(np.array(viewer.cam.position()) - pos) > 0

    # The method is switched on the page.
    Select(d.find_element(By.ID, "method0")).select_by_value("ris")
    d.find_element(By.ID, "count0").send_keys("8")
    d.find_element(By.ID, "apply0").click()
    wait(d, lambda: data(d, "method0") == "ris", "the method switches")
    assert viewer.views[0].keys == {"candidates.count": "8"}
    n = num(d, "frames0")
    wait(d, lambda: num(d, "frames0") > n + 2, "frames of the new method")
    # A bad key is refused with the renderer's message, and the view keeps rendering.
    d.find_element(By.ID, "keys0").send_keys("reuse.nonsense=1")
    d.find_element(By.ID, "apply0").click()
    wait(d, lambda: "unknown key" in d.find_element(By.ID, "msg").text, "the error is shown")
    assert viewer.views[0].method == "ris"
    d.find_element(By.ID, "keys0").clear()

    # The split view: two methods on the same camera, each with its own frame time.
    d.find_element(By.ID, "split").click()
    wait(d, lambda: data(d, "split") == "1" and num(d, "frames1") >= 3, "the split view renders")
    # The labels follow the frames shown (at the display rate), which may come after the counts.
    wait(d, lambda: "power" in d.find_element(By.ID, "label1").text and "ms" in d.find_element(By.ID, "label1").text,
         "the second view's label shows its method and frame time")
    wait(d, lambda: num(d, "ms0") > 0 and num(d, "ms1") > 0, "both views report a frame time")
    # The divider drags.
    divider = d.find_element(By.ID, "divider")
    ActionChains(d).click_and_hold(divider).move_by_offset(-stage.size["width"] // 4, 0).release().perform()
    wait(d, lambda: abs(viewer.divider - 0.25) < 0.05, "the divider moves to a quarter")

    # A reference of this still camera, and the error overlay with its RMSE.
    ref_spp = d.find_element(By.ID, "refspp")
    ref_spp.clear()
    ref_spp.send_keys("32")
    d.find_element(By.ID, "reference").click()
    wait(d, lambda: data(d, "reference") == "1", "the reference is computed")
    Select(d.find_element(By.ID, "overlay")).select_by_value("error")
    wait(d, lambda: data(d, "kind0") == "error" and data(d, "rmse0") != "", "the error overlay and RMSE")
    shots = ROOT / "results" / "pytest-viewer"
    shots.mkdir(parents=True, exist_ok=True)
    Select(d.find_element(By.ID, "overlay")).select_by_value("none")
    wait(d, lambda: data(d, "kind0") == "frame", "back to the image")
    d.save_screenshot(str(shots / "viewer_screenshot.png"))

    # Save: the EXR, PNG and JSON, and the EXR is what the API renders for the same cameras.
    d.find_element(By.ID, "save0").click()
    wait(d, lambda: data(d, "saved0") != "", "the image is saved")
    files = [Path(p) for p in data(d, "saved0").split("\n")]
    assert [p.suffix for p in files] == [".exr", ".png", ".json"] and all(p.is_file() for p in files)
    saved = json.loads(files[2].read_text())
    assert saved["method"] == "ris" and saved["viewer"]["accumulated_frames"] >= 1
    replayed = rv.replay(viewer.scene, saved["viewer"]).accumulated()
    assert np.array_equal(replayed, read_exr(files[0]))
