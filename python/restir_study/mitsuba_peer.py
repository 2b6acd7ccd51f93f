"""The study's peer renderer: Mitsuba 3's `direct` integrator on a scene as `restir export` writes it.

The study method `mitsuba[direct]` (preset `peer`) runs this module as a command, so that it
resumes, logs and reports like a `restir render`:

    python -m restir_study.mitsuba_peer EXPORT_DIR --frames N --seed S --reference REF.exr \\
        --out OUT.exr [--save-frames 1] [--variant llvm_ad_rgb|scalar_rgb]

Each "frame" is one more pass of 1 sample per pixel (independent seeds), accumulated into the
mean as the renderer's film accumulates its frames; the JSON has the renderer's keys
(`frames` with `ms`, `rmse`, `relmse`; `rmse`, `relmse`, `timings_ms`, `nan_count`, `command`) so
the curves and the equal-time table treat both alike. Mitsuba's first pass includes its JIT
compilation (llvm variant); the scene load (its BVH build) is `timings_ms.build`.

What both renderers compute the same way (tests/python/test_mitsuba_crosscheck.py checks it on
the Cornell box): direct lighting, Lambertian receivers shaded on both sides (`twosided` around
`diffuse`), geometric normals, one-sided area emitters along the counter-clockwise normal, box
pixel filter with jittered samples, pinhole camera with a vertical fov, and reflected light
only: Mitsuba with `hide_emitters`, the renderer with `--aov reflected`. Textured materials and
two-sided emitters are refused with a message (they would need more than this mapping).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .exr import read_exr, write_exr

__all__ = ["parse_obj_mtl", "build_mitsuba_scene", "choose_variant", "render", "main"]


class PeerError(Exception):
    pass


def parse_obj_mtl(obj_path: Path):
    """Positions, faces grouped by material (triangulated as fans, 0-based) and materials
    {name: {"Kd": [..], "Ke": [..], "two_sided": bool, "texture": str | None}} of an exported
    OBJ/MTL pair."""
    verts, faces, mtllibs, cur = [], {}, [], None
    for lineno, line in enumerate(Path(obj_path).read_text().splitlines(), 1):
        tok = line.split("#", 1)[0].split()
        if not tok:
            continue
        if tok[0] == "v":
            verts.append([float(x) for x in tok[1:4]])
        elif tok[0] == "usemtl":
            cur = tok[1]
        elif tok[0] == "mtllib":
            mtllibs.append(" ".join(tok[1:]))
        elif tok[0] == "f":
            idx = []
            for t in tok[1:]:
                i = int(t.split("/")[0])
                idx.append(i - 1 if i > 0 else len(verts) + i)
            for k in range(1, len(idx) - 1):
                faces.setdefault(cur, []).append((idx[0], idx[k], idx[k + 1]))
        elif tok[0] in ("vt", "vn", "o", "g", "s"):
            pass
        else:
            raise PeerError(f"{obj_path}:{lineno}: unexpected OBJ statement {tok[0]!r}")
    mats, cur = {}, None
    for lib in mtllibs:
        for line in (Path(obj_path).parent / lib).read_text().splitlines():
            tok = line.split("#", 1)[0].split()
            if not tok:
                continue
            if tok[0] == "newmtl":
                cur = tok[1]
                mats[cur] = {"Kd": [0.8, 0.8, 0.8], "Ke": None, "two_sided": False, "texture": None}
            elif tok[0] in ("Kd", "Ke"):
                mats[cur][tok[0]] = [float(x) for x in tok[1:4]]
            elif tok[0] == "two_sided":
                mats[cur]["two_sided"] = tok[1] != "0"
            elif tok[0] == "map_Kd":
                mats[cur]["texture"] = " ".join(tok[1:])
    for m in faces:
        if m not in mats:  # faces without a material are grey 0.8 in the renderer
            mats[m] = {"Kd": [0.8, 0.8, 0.8], "Ke": None, "two_sided": False, "texture": None}
    return np.asarray(verts, dtype=np.float64), faces, mats


def build_mitsuba_scene(mi, export_dir: Path, tmp_dir: Path, spp: int = 1, hide_emitters: bool = False):
    """A Mitsuba scene dict for an exported scene (one OBJ with face normals per material) and
    the exported camera."""
    export_dir, tmp_dir = Path(export_dir), Path(tmp_dir)
    cam = json.loads((export_dir / "camera.json").read_text())
    verts, faces, mats = parse_obj_mtl(export_dir / "scene.obj")
    scene = {
        "type": "scene",
        "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 1, "hide_emitters": hide_emitters},
        "sensor": {
            "type": "perspective",
            "fov_axis": "y",
            "fov": float(cam["fov_y_deg"]),
            "to_world": mi.ScalarTransform4f().look_at(origin=cam["position"], target=cam["target"], up=cam["up"]),
            "film": {"type": "hdrfilm", "width": int(cam["width"]), "height": int(cam["height"]),
                     "rfilter": {"type": "box"}, "pixel_format": "rgb", "component_format": "float32"},
            "sampler": {"type": "independent", "sample_count": int(spp)},
        },
    }
    n_emitters = 0
    for k, (name, tris) in enumerate(faces.items()):
        mat = mats[name]
        if mat["texture"]:
            raise PeerError(f"{export_dir}: material {name!r} has a texture ({mat['texture']}); the Mitsuba peer "
                            "maps untextured materials only")
        used = sorted({i for t in tris for i in t})
        remap = {old: new for new, old in enumerate(used)}
        path = tmp_dir / f"mesh_{k}.obj"
        with open(path, "w") as f:
            for i in used:
                f.write("v %.9g %.9g %.9g\n" % tuple(verts[i]))
            for t in tris:
                f.write("f %d %d %d\n" % tuple(remap[i] + 1 for i in t))
        shape = {
            "type": "obj", "filename": str(path), "face_normals": True,
            "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": mat["Kd"]}}},
        }
        ke = mat["Ke"]
        if ke is not None and max(ke) > 0:
            if mat["two_sided"]:
                raise PeerError(f"{export_dir}: material {name!r} is a two-sided emitter; the Mitsuba peer maps "
                                "one-sided area emitters only")
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": ke}}
            n_emitters += 1
        scene[f"shape_{k}_{name}"] = shape
    if n_emitters == 0:
        raise PeerError(f"{export_dir}: the scene has no emitters")
    return scene, cam


def llvm_library() -> str | None:
    """An LLVM 19 or newer shared library (Debian's libllvm19 and later): older ones load, but
    abort the process on the IR Dr.Jit 1.5 emits (seen with Debian 12's LLVM 14 and 15)."""
    import glob
    import re

    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env:
        return env
    found = []
    for d in ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib"):
        for path in glob.glob(f"{d}/libLLVM*.so*") + glob.glob(f"/usr/lib/llvm-*/lib/libLLVM*.so*"):
            m = re.search(r"libLLVM[-.]?(\d+)", os.path.basename(path)) or re.search(r"llvm-(\d+)", path)
            if m and int(m.group(1)) >= 19:
                found.append((int(m.group(1)), path))
    return max(found)[1] if found else None


def choose_variant(mi, wanted: str | None = None) -> str:
    """`llvm_ad_rgb` where an LLVM 19+ library is installed (llvm_library), else `scalar_rgb`."""
    if not wanted:
        lib = llvm_library()
        if lib:
            os.environ["DRJIT_LIBLLVM_PATH"] = lib
    for v in ([wanted] if wanted else (["llvm_ad_rgb"] if llvm_library() else []) + ["scalar_rgb"]):
        try:
            mi.set_variant(v)
            return v
        except Exception as e:  # noqa: BLE001 - Dr.Jit raises ImportError or RuntimeError without LLVM
            if wanted:
                raise PeerError(f"Mitsuba variant {v} is not available here: {e}") from e
    raise PeerError("no Mitsuba variant could be set")


def _png(path: Path, img: np.ndarray) -> None:
    """The renderer's PNG preview: clamp to [0, 1], sRGB encode, 8 bits."""
    from PIL import Image

    v = np.clip(np.nan_to_num(img, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)
    s = np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1.0 / 2.4) - 0.055)
    Image.fromarray(np.rint(s * 255.0).astype(np.uint8), "RGB").save(path)


def _metrics(img: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    d = img.astype(np.float64) - ref
    return float(np.sqrt(np.mean(d * d))), float(np.mean(d * d / (ref * ref + 0.01)))


def render(export_dir: Path, frames: int, seed: int, reference: Path, out: Path, save_frames=(), command=None,
           variant: str | None = None) -> dict:
    """Renders `frames` passes of 1 spp, writes OUT.exr/.png/.json (and OUT_fNNNN for save_frames)."""
    import mitsuba as mi

    out = Path(out)
    if out.suffix != ".exr":
        raise PeerError(f"--out {out}: expected a path ending in .exr")
    if not out.parent.is_dir():
        raise PeerError(f"--out {out}: directory {out.parent} does not exist")
    ref = read_exr(reference).astype(np.float64)
    var_name = choose_variant(mi, variant)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="restir-mitsuba-") as tmp:
        scene_dict, cam = build_mitsuba_scene(mi, Path(export_dir), Path(tmp), spp=1, hide_emitters=True)
        scene = mi.load_dict(scene_dict)
    load_ms = (time.perf_counter() - t0) * 1000
    if ref.shape != (int(cam["height"]), int(cam["width"]), 3):
        raise PeerError(f"{reference}: reference is {ref.shape[1]}x{ref.shape[0]}, the export "
                        f"{cam['width']}x{cam['height']}")
    total = np.zeros_like(ref)
    records = []
    stem = out.with_suffix("")
    for f in range(1, frames + 1):
        t1 = time.perf_counter()
        img = np.array(mi.render(scene, spp=1, seed=int(seed) * 1_000_003 + f), dtype=np.float64)[:, :, :3]
        ms = (time.perf_counter() - t1) * 1000
        total += img
        mean = total / f
        rmse, relmse = _metrics(mean, ref)
        records.append({"frame": f, "ms": ms, "rmse": rmse, "relmse": relmse, "stages": {"shading": ms}})
        if f in save_frames:
            write_exr(f"{stem}_f{f:04d}.exr", mean)
            _png(Path(f"{stem}_f{f:04d}.png"), mean)
    mean = total / frames
    rmse, relmse = _metrics(mean, ref)
    j = {"version": f"mitsuba {mi.__version__}", "command": list(command or []), "method": "mitsuba[direct]",
         "mitsuba": {"version": mi.__version__, "variant": var_name, "integrator": "direct", "hide_emitters": True},
         "aov": "reflected", "scene": {"export": str(export_dir)}, "seed": int(seed), "width": int(cam["width"]),
         "height": int(cam["height"]), "spp": 1, "frame_count": frames, "frames": records,
         "timings_ms": {"load": load_ms, "build": load_ms, "render": sum(r["ms"] for r in records)},
         "reference": str(reference), "rmse": rmse, "relmse": relmse,
         "nan_count": int((~np.isfinite(mean)).any(axis=2).sum())}
    write_exr(out, mean)
    _png(out.with_suffix(".png"), mean)
    tmp_json = out.with_suffix(".json.tmp")
    tmp_json.write_text(json.dumps(j, indent=2) + "\n")
    os.replace(tmp_json, out.with_suffix(".json"))
    return j


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="python -m restir_study.mitsuba_peer", description=__doc__.split("\n")[0])
    ap.add_argument("export_dir", help="a folder written by `restir export` (scene.obj, scene.mtl, camera.json)")
    ap.add_argument("--frames", type=int, required=True, help="passes of 1 spp, accumulated")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--reference", required=True, help="REF.exr of reflected light only (restir reference --aov reflected)")
    ap.add_argument("--out", required=True, help="OUT.exr; OUT.png and OUT.json are written beside it")
    ap.add_argument("--save-frames", default="", help="comma-separated 1-based frames also written (OUT_f0001.exr)")
    ap.add_argument("--variant", help="Mitsuba variant (default: llvm_ad_rgb where available, else scalar_rgb)")
    args = ap.parse_args(argv)
    try:
        if args.frames < 1:
            raise PeerError(f"--frames {args.frames}: expected at least 1")
        save = tuple(int(x) for x in args.save_frames.split(",") if x.strip())
        render(Path(args.export_dir), args.frames, args.seed, Path(args.reference), Path(args.out), save,
               [sys.executable, "-m", "restir_study.mitsuba_peer", *argv], args.variant)
    except (PeerError, FileNotFoundError, ValueError) as e:
        print(f"mitsuba_peer: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
