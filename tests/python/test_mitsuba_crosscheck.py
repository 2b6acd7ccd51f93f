"""Cross-check of `restir reference` against Mitsuba 3 on the exported Cornell box, and on a
glTF emitter with an emissive texture (test_mitsuba_crosscheck_emissive_texture).

The renderer exports the scene (`restir export cornell`), Mitsuba 3 (scalar_rgb, `direct`
integrator with emitter and BSDF samples, box pixel filter, pinhole camera with a vertical
fov) renders the exported OBJ/MTL, and both images are compared:

  (a) the image means agree within 0.5% per channel, with sample counts chosen so that the
      standard error of the difference of the means is at most a quarter of that (asserted);
  (b) every pixel and channel agrees within its combined standard error:
      z = (a - b) / sqrt(var_a + var_b), var_a from REF.var.exr (variance of the mean),
      var_b the sample variance over K independent Mitsuba renders divided by K, and
      |z| below the Sidak-corrected two-sided normal quantile over all pixels*channels at
      an overall alpha of 1e-3. Pixels where both variances are zero must agree to 1e-6
      (relative to the value for bright pixels such as the emitter itself).

Model shared by both sides: direct lighting only; Lambertian receivers shaded two-sided
(Mitsuba: `twosided` around `diffuse`); geometric normals (`face_normals`); one-sided emitters
that emit along the counter-clockwise winding normal (Mitsuba's `area` emitter) and show Le
when seen from the front; box filter; image row 0 at the top; camera right = forward x up.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

WIDTH = HEIGHT = 64
REF_SPP = 8192          # restir reference: ~6 s on 2 cores at 64x64
MI_RENDERS = 32         # K independent Mitsuba renders (K - 1 degrees of freedom for var_b)
MI_SPP = 256            # spp of each Mitsuba render (32 x 256 = 8192 spp in all, ~25 s)
MEAN_TOL = 0.005        # (a): relative difference of the image means, per channel
MEAN_SE_MAX = MEAN_TOL / 4   # the mean test must be at least a 4-sigma test
ALPHA = 1e-3            # (b): family-wise false-alarm rate of the per-pixel test
ZERO_VAR_TOL = 1e-6


def _ensure(module: str, pip_spec: str):
    """Import `module`, installing `pip_spec` into this interpreter first if it is missing."""
    try:
        return importlib.import_module(module)
    except ImportError:
        subprocess.run([sys.executable, "-m", "pip", "install", "-q",
                        "--disable-pip-version-check", pip_spec], check=True)
        importlib.invalidate_caches()
        return importlib.import_module(module)


def _read_exr(path: Path) -> np.ndarray:
    _ensure("OpenEXR", "OpenEXR==3.5.3")
    try:
        from restir_study.exr import read_exr
    except ImportError:  # the package is not installed (pip install -e python): use the tree
        sys.path.insert(0, str(ROOT / "python"))
        from restir_study.exr import read_exr
    return read_exr(path).astype(np.float64)


def _restir_bin() -> Path:
    env = os.environ.get("RESTIR_BIN")
    if env:
        p = Path(env)
        if not p.is_absolute() and not p.exists():
            p = ROOT / p
        if not p.exists():
            pytest.fail(f"RESTIR_BIN={env} does not exist")
        return p.resolve()
    p = ROOT / "build" / "restir"
    if not p.exists():
        pytest.skip("restir is not built (set RESTIR_BIN or build build/restir)")
    return p


def _run(cmd: list) -> None:
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")


def _peer():
    """The study's Mitsuba peer module (scene mapping shared with `mitsuba[direct]`)."""
    try:
        from restir_study import mitsuba_peer
    except ImportError:  # the package is not installed (pip install -e python): use the tree
        sys.path.insert(0, str(ROOT / "python"))
        from restir_study import mitsuba_peer
    return mitsuba_peer


def sidak_z(n_tests: int, alpha: float) -> float:
    per_test = -math.expm1(math.log1p(-alpha) / n_tests)  # 1 - (1 - alpha)^(1/n)
    return statistics.NormalDist().inv_cdf(1.0 - per_test / 2.0)


def z_scores(a, var_a, b, var_b):
    """z per pixel/channel, and the mask of entries where both variances are zero."""
    var = var_a + var_b
    both_zero = var <= 0.0
    z = np.where(both_zero, 0.0, (a - b) / np.sqrt(np.where(both_zero, 1.0, var)))
    return z, both_zero


def compare(a, var_a, renders, timings: dict) -> None:
    """(a) and (b) of the module docstring for the renderer's image `a` (variance of the mean
    `var_a`) against K independent Mitsuba renders, and the orientation check."""
    b = renders.mean(axis=0)
    var_b = renders.var(axis=0, ddof=1) / len(renders)

    n = a.shape[0] * a.shape[1]
    mean_a, mean_b = a.mean(axis=(0, 1)), b.mean(axis=(0, 1))
    # Standard error of each image mean; pixels are independent on both sides.
    se_mean = np.sqrt(var_a.sum(axis=(0, 1)) + var_b.sum(axis=(0, 1))) / n
    rel_diff = (mean_a - mean_b) / mean_b
    rel_se = se_mean / mean_b

    z, both_zero = z_scores(a, var_a, b, var_b)
    z_max = sidak_z(z.size, ALPHA)
    worst = np.unravel_index(np.argmax(np.abs(z)), z.shape)
    # Orientation check: the horizontally mirrored Mitsuba image must fail clearly, so the test
    # does see the camera convention (a mirrored camera would not pass by symmetry).
    z_mirror, _ = z_scores(a, var_a, b[:, ::-1], var_b[:, ::-1])

    summary = {
        "mean_restir": mean_a.tolist(), "mean_mitsuba": mean_b.tolist(),
        "mean_rel_diff": rel_diff.tolist(), "mean_rel_se": rel_se.tolist(),
        "max_abs_z": float(np.abs(z).max()), "worst_pixel_row_col_channel": [int(i) for i in worst],
        "z_threshold": z_max, "n_tests": int(z.size), "both_zero_var": int(both_zero.sum()),
        "max_abs_z_mirrored": float(np.abs(z_mirror).max()),
        "z_std": float(z[~both_zero].std()),
        **timings,
    }
    print("\nmitsuba cross-check:", json.dumps(summary, indent=1))

    # (a) image means.
    assert (rel_se <= MEAN_SE_MAX).all(), f"mean test too noisy: rel SE {rel_se} > {MEAN_SE_MAX}"
    assert (np.abs(rel_diff) < MEAN_TOL).all(), (
        f"image means differ: restir {mean_a}, mitsuba {mean_b}, rel {rel_diff} (SE {rel_se})")

    # (b) per pixel.
    diff0 = np.abs(a - b)[both_zero]
    scale0 = np.maximum(1.0, np.abs(b[both_zero]))
    assert (diff0 <= ZERO_VAR_TOL * scale0).all(), (
        f"zero-variance pixels differ by up to {diff0.max() if diff0.size else 0}")
    assert np.abs(z).max() < z_max, (
        f"max |z| = {np.abs(z).max():.2f} >= {z_max:.2f} at (row, col, channel) {worst}: "
        f"restir {a[worst]:.6g} +- {math.sqrt(var_a[worst]):.3g}, "
        f"mitsuba {b[worst]:.6g} +- {math.sqrt(var_b[worst]):.3g}; "
        f"{int((np.abs(z) >= z_max).sum())} entries over the threshold")
    assert np.abs(z_mirror).max() > 3 * z_max, "a mirrored image would pass: test is blind"


def test_mitsuba_crosscheck_cornell(tmp_path):
    mi = _ensure("mitsuba", "mitsuba==3.9.1")
    mi.set_variant("scalar_rgb")
    restir = _restir_bin()
    timings = {}

    # The renderer: export, then the reference of the exported scene.json (export round trip).
    export_dir = tmp_path / "export"
    _run([restir, "export", "cornell", "--width", WIDTH, "--height", HEIGHT, "--quiet",
          "--out", export_dir])
    t0 = time.perf_counter()
    ref_exr = tmp_path / "ref.exr"
    _run([restir, "reference", export_dir / "scene.json", "--spp", REF_SPP, "--width", WIDTH,
          "--height", HEIGHT, "--seed", 1, "--quiet", "--out", ref_exr])
    timings["restir_reference_s"] = time.perf_counter() - t0
    a = _read_exr(ref_exr)
    var_a = _read_exr(tmp_path / "ref.var.exr")
    assert a.shape == (HEIGHT, WIDTH, 3) and var_a.shape == a.shape
    assert np.isfinite(a).all() and np.isfinite(var_a).all() and (var_a >= 0).all()

    # Mitsuba 3: K independent renders (widely spaced seeds).
    scene_dict, cam = _peer().build_mitsuba_scene(mi, export_dir, tmp_path, spp=MI_SPP)
    assert (cam["width"], cam["height"]) == (WIDTH, HEIGHT)
    scene = mi.load_dict(scene_dict)
    t0 = time.perf_counter()
    renders = np.stack([np.array(mi.render(scene, spp=MI_SPP, seed=1 + 1_000_003 * k),
                                 dtype=np.float64)[:, :, :3]
                        for k in range(MI_RENDERS)])
    timings["mitsuba_s"] = time.perf_counter() - t0
    assert renders.shape == (MI_RENDERS, HEIGHT, WIDTH, 3) and np.isfinite(renders).all()
    compare(a, var_a, renders, timings)


def test_mitsuba_crosscheck_emissive_texture(tmp_path):
    """tests/data/loaders/emissive_texture.gltf (a plane under an emitter whose emission is a 2x2
    glTF emissiveTexture times its factor and strength) seen from below, against Mitsuba 3 with
    the same quad as an area emitter whose radiance is a bitmap of factor x texel (nearest
    lookup, the glTF texture coordinate t as Mitsuba's v = 1 - t): the emissive texture read by
    an independent renderer."""
    mi = _ensure("mitsuba", "mitsuba==3.9.1")
    mi.set_variant("scalar_rgb")
    restir = _restir_bin()
    gltf = ROOT / "tests" / "data" / "loaders" / "emissive_texture.gltf"
    cam = {"position": [0, -1.8, 0.5], "target": [0, 0, 0.55], "up": [0, 0, 1], "fov_y_deg": 60,
           "width": WIDTH, "height": HEIGHT}
    scene_json = tmp_path / "scene.json"
    scene_json.write_text(json.dumps({"camera": cam, "meshes": [{"file": str(gltf)}]}))
    ref_exr = tmp_path / "ref.exr"
    t0 = time.perf_counter()
    _run([restir, "reference", scene_json, "--spp", REF_SPP, "--seed", 1, "--quiet", "--out", ref_exr])
    timings = {"restir_reference_s": time.perf_counter() - t0}
    a, var_a = _read_exr(ref_exr), _read_exr(tmp_path / "ref.var.exr")

    # Mitsuba: factor x strength x the texels (linear), as a float bitmap; the quad as an OBJ.
    doc = json.loads(gltf.read_text())
    mat = doc["materials"][1]
    factor = np.array(mat["emissiveFactor"]) * mat["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"]
    from PIL import Image
    import base64
    import io
    png = Image.open(io.BytesIO(base64.b64decode(doc["images"][0]["uri"].split(",", 1)[1]))).convert("RGB")
    srgb = np.asarray(png, dtype=np.float64) / 255.0
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    _ensure("OpenEXR", "OpenEXR==3.5.3")
    from restir_study.exr import write_exr
    write_exr(tmp_path / "radiance.exr", (linear * factor).astype(np.float32))
    corners = [(-0.5, -0.5, 1), (-0.5, 0.5, 1), (0.5, 0.5, 1), (0.5, -0.5, 1)]  # the glTF's, counter-clockwise seen from below
    obj = tmp_path / "light.obj"
    obj.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in corners)
                   + "".join(f"vt {x + 0.5} {1 - (y + 0.5)}\n" for x, y, z in corners)
                   + "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "direct"},
        "sensor": {"type": "perspective", "fov_axis": "y", "fov": float(cam["fov_y_deg"]),
                   "to_world": T().look_at(origin=cam["position"], target=cam["target"], up=cam["up"]),
                   "film": {"type": "hdrfilm", "width": WIDTH, "height": HEIGHT, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": MI_SPP}},
        "floor": {"type": "rectangle", "to_world": T().scale([50, 50, 1]),
                  "bsdf": {"type": "twosided", "material": {"type": "diffuse",
                                                            "reflectance": {"type": "rgb", "value": [0.5, 0.6, 0.7]}}}},
        "light": {"type": "obj", "filename": str(obj), "face_normals": True,
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}},
                  "emitter": {"type": "area", "radiance": {"type": "bitmap", "filename": str(tmp_path / "radiance.exr"),
                                                            "filter_type": "nearest", "raw": True}}},
    })
    t0 = time.perf_counter()
    renders = np.stack([np.array(mi.render(scene, spp=MI_SPP, seed=1 + 1_000_003 * k), dtype=np.float64)[:, :, :3]
                        for k in range(MI_RENDERS)])
    timings["mitsuba_s"] = time.perf_counter() - t0
    # Both quadrants' colours are in view, so a swapped texture would fail.
    assert a.max() > 1.0
    compare(a, var_a, renders, timings)
