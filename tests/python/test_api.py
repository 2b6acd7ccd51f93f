"""The Python API (restirlab): an API render is bit-identical to `restir render` with the same
arguments (the two share one code path), the reference to `restir reference`, the images are
numpy arrays of the right shape, rendering releases the GIL, and bad input raises
restirlab.InputError with the renderer's message.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, restir_bin

restirlab = pytest.importorskip("restirlab", reason="restirlab not installed (scripts/setup.sh installs it)")
from restir_study.exr import read_exr  # noqa: E402

W, H = 64, 48


def cli_render(tmp: Path, scene: str, method: str, frames: int, seed: int, sets: dict, name: str) -> Path:
    out = tmp / f"{name}.exr"
    cmd = [str(restir_bin()), "render", scene, "--method", method, "--frames", str(frames), "--width", str(W),
           "--height", str(H), "--seed", str(seed), "--quiet", "--out", str(out)]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v}"]
    subprocess.run(cmd, check=True, capture_output=True)
    return out


# (scene, method, scene keys, method keys): a static scene, the poster's method with unbiased
# weights and an orbiting camera, and an animated scene (the frame loop poses it each frame).
CASES = [
    ("cornell", "restir", {}, {"reuse.weights": "unbiased"}),
    ("city", "restir-bvh", {}, {"bvh.mode": "defensive", "camera.orbit": 2}),
    ("fairground", "restir", {"scene.emitters": 1000, "scene.animate": "true"}, {"candidates.source": "tree"}),
    ("mess", "power", {}, {}),
]


@pytest.mark.parametrize("scene,method,scene_keys,keys", CASES, ids=[c[0] + "-" + c[1] for c in CASES])
def test_api_render_is_the_cli_render(tmp_path, scene, method, scene_keys, keys):
    frames, seed = 5, 7
    exr = cli_render(tmp_path, scene, method, frames, seed, {**scene_keys, **keys}, "cli")
    s = restirlab.Scene(scene, keys=scene_keys, width=W, height=H)
    r = restirlab.Renderer(s, method, keys=keys, seed=seed)
    report = r.render(frames)
    assert report["frame"] == frames and r.frames == frames
    api = r.accumulated()
    assert api.dtype == np.float32 and api.shape == (H, W, 3)
    cli = read_exr(exr)
    assert np.array_equal(api, cli), f"max difference {np.abs(api - cli).max()}"
    # The run JSON names what ran, as the CLI's does.
    cli_json = json.loads(exr.with_suffix(".json").read_text())
    api_json = r.json()
    for k in ("method", "params", "seed", "width", "height", "emitters", "triangles", "simd", "scene"):
        assert api_json[k] == cli_json[k], k
    # Saving writes the same files `restir render` writes.
    files = r.save(tmp_path / "api.exr")
    assert [p.name for p in files] == ["api.exr", "api.png", "api.json"]
    assert np.array_equal(read_exr(files[0]), cli)


def test_animated_scene_time(tmp_path):
    """scene.time on an animated scene: the API's frame is the CLI's."""
    keys = {"scene.emitters": 1000, "scene.animate": "true", "scene.time": 0.75}
    exr = cli_render(tmp_path, "fairground", "power", 2, 3, keys, "t")
    r = restirlab.Renderer(restirlab.Scene("fairground", keys=keys, width=W, height=H), "power", seed=3)
    r.render(2)
    assert np.array_equal(r.accumulated(), read_exr(exr))


def test_frames_rendered_one_at_a_time_are_one_run(tmp_path):
    """render(1) five times is render(5): the frame sequence continues across calls."""
    s = restirlab.Scene("mess", width=W, height=H)
    a, b = restirlab.Renderer(s, "restir"), restirlab.Renderer(s, "restir")
    a.render(5)
    for _ in range(5):
        b.render(1)
    assert np.array_equal(a.accumulated(), b.accumulated())
    assert np.array_equal(a.image(), b.image())


def test_frame_image_and_restart(tmp_path):
    s = restirlab.Scene("cornell", width=W, height=H)
    r = restirlab.Renderer(s, "power")
    assert r.stages == {}
    r.render(1)
    # After one frame the accumulation is that frame.
    assert np.array_equal(r.image(), r.accumulated())
    r.render(3)
    assert r.accumulated_frames == 4 and set(r.stages) >= {"primary", "shading"}
    r.restart_accumulation()
    r.render(1)
    assert r.accumulated_frames == 1 and r.frames == 5
    assert np.array_equal(r.image(), r.accumulated())


def test_camera_moves_the_image():
    s = restirlab.Scene("cornell", width=W, height=H)
    a, b = restirlab.Renderer(s, "restir"), restirlab.Renderer(s, "restir")
    c = a.scene_camera(1)
    assert (c.width, c.height) == (W, H)
    # The scene's camera set by hand is the scene's camera.
    b.camera = restirlab.make_camera(c.position, c.target, c.up, c.fov)
    a.render(2)
    b.render(2)
    assert np.array_equal(a.accumulated(), b.accumulated())
    # Moved, it sees something else: the two mean images differ by far more than their noise
    # (per pixel, the squared difference over the sum of the means' variances is about 1 when
    # they estimate the same image).
    b.camera = restirlab.make_camera(np.array(c.position) + np.array([1.0, 0.0, 0.0]), c.target, c.up, c.fov)
    b.restart_accumulation()
    a.restart_accumulation()
    fa, fb = [], []
    for _ in range(8):
        a.render(1), b.render(1)
        fa.append(a.image()), fb.append(b.image())
    fa, fb = np.array(fa, np.float64), np.array(fb, np.float64)
    var = fa.var(axis=0, ddof=1) / 8 + fb.var(axis=0, ddof=1) / 8
    chi = np.mean((fa.mean(axis=0) - fb.mean(axis=0)) ** 2 / (var + 1e-12))
    assert chi > 4, chi
    b.camera = None  # back to the scene's camera
    assert b.camera is None


def test_reference_is_the_cli_reference(tmp_path):
    out = tmp_path / "ref.exr"
    subprocess.run([str(restir_bin()), "reference", "mess", "--width", str(W), "--height", str(H), "--spp", "8",
                    "--seed", "3", "--quiet", "--out", str(out)], check=True, capture_output=True)
    s = restirlab.Scene("mess", width=W, height=H)
    img, spp, rel_err = restirlab.reference(s, spp=8, seed=3)
    assert spp == 8 and rel_err > 0
    assert np.array_equal(img, read_exr(out))


def test_json_scene_text():
    """A JSON scene given as text: a built-in scene and an OBJ quad made an emitter."""
    text = json.dumps({
        "camera": {"position": [0, 1, 4], "target": [0, 1, 0], "fov_y_deg": 40, "width": W, "height": H},
        "meshes": [{"builtin": "cornell"},
                   {"file": str(ROOT / "tests" / "data" / "loaders" / "quad.obj"),
                    "transform": {"translate": [0, 0.5, 0]}, "material": {"emission": [5, 5, 5]}}]})
    s = restirlab.Scene(text)
    quad = restirlab.Scene(ROOT / "tests" / "data" / "loaders" / "quad.obj")
    assert s.source == "<scene text>" and s.triangles == restirlab.Scene("cornell").triangles + quad.triangles
    r = restirlab.Renderer(s, "power")
    r.render(2)
    assert r.accumulated().shape == (H, W, 3) and r.accumulated().max() > 0


def test_errors_are_exceptions():
    with pytest.raises(restirlab.InputError, match="no such file, and not a built-in scene"):
        restirlab.Scene("no_such_scene.obj")
    with pytest.raises(ValueError, match=r"<scene text>:1:\d+: JSON syntax error"):
        restirlab.Scene("{ not json")
    with pytest.raises(restirlab.InputError, match="scene.* keys only"):
        restirlab.Scene("cornell", keys={"reuse.k": 4})
    s = restirlab.Scene("cornell", width=W, height=H)
    with pytest.raises(restirlab.InputError, match="unknown key"):
        restirlab.Renderer(s, "restir", keys={"reuse.kk": 4})
    with pytest.raises(restirlab.InputError, match="reuse.k"):
        restirlab.Renderer(s, "restir", keys={"reuse.k": "many"})
    with pytest.raises(restirlab.InputError, match="method"):
        restirlab.Renderer(s, "no-such-method")
    with pytest.raises(restirlab.InputError, match="--frames"):
        restirlab.Renderer(s, "restir", spp=2)
    with pytest.raises(restirlab.InputError, match="scene keys belong to the loaded scene"):
        restirlab.Renderer(s, "restir", keys={"scene.seed": 2})
    r = restirlab.Renderer(s, "power")
    with pytest.raises(restirlab.InputError, match="frames"):
        r.render(0)
    with pytest.raises(restirlab.InputError, match="ending in .exr"):
        r.save("out.png")


def test_render_releases_the_gil():
    """While a long render runs in a thread, Python code runs in this one. With the GIL held
    through the render, this thread would run only before and after it."""
    s = restirlab.Scene("mess", width=W, height=H)
    r = restirlab.Renderer(s, "restir")
    r.render(1)
    started = threading.Event()

    def work():
        started.set()
        r.render(150)

    t = threading.Thread(target=work)
    t.start()
    started.wait()
    ticks = 0
    while t.is_alive():
        ticks += 1
        t.join(0.001)
    assert r.frames == 151
    assert ticks > 20, ticks


def test_the_documented_example_runs():
    """docs/python.md shows python/examples/first_frames.py (test_docs_code keeps them equal)."""
    r = subprocess.run([sys.executable, str(ROOT / "python" / "examples" / "first_frames.py")], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    assert lines[0].startswith("reference: 128 spp") and len(lines) == 9
    # Each method's RMSE falls as frames accumulate.
    for block in (lines[1:5], lines[5:9]):
        rmse = [float(line.rsplit(" ", 1)[1]) for line in block]
        assert rmse[-1] < rmse[0], block
