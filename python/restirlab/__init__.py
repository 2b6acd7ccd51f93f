"""ReSTIR Lab from Python: load a scene, render any method frame by frame, read the images as
numpy arrays. Every call runs the code `restir` runs (one code path), so an API render is
bit-identical to `restir render` with the same arguments.

    import restirlab
    scene = restirlab.Scene("city", width=480, height=270)
    r = restirlab.Renderer(scene, "restir-bvh", keys={"bvh.mode": "defensive"})
    r.render(frames=20)             # releases the GIL
    img = r.accumulated()           # (270, 480, 3) float32, linear radiance
    ref = restirlab.reference(scene, rel_err=0.02)

Keys are the `--set` keys of `restir` (docs/usage.md): `scene.*` keys go to Scene, the others to
Renderer. Bad input raises restirlab.InputError (a ValueError) with the renderer's message.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from . import _core
from ._core import Camera, InputError

__all__ = ["Camera", "InputError", "Scene", "Renderer", "reference", "methods", "builtin_scenes", "set_threads",
           "simd_target", "make_camera", "__version__"]
__version__ = _core.version


def methods() -> list[str]:
    """The method names `restir render --method` takes."""
    return list(_core.methods())


def builtin_scenes() -> list[str]:
    """The built-in scene names."""
    return list(_core.builtin_scenes())


def set_threads(n: int) -> None:
    """Worker threads for every render (0: all cores). Images do not depend on it."""
    _core.set_threads(int(n))


def simd_target() -> str:
    """The instruction set the SIMD kernels run with on this machine (RESTIR_SIMD pins one)."""
    return _core.simd_target()


def make_camera(position: Sequence[float], target: Sequence[float], up: Sequence[float] = (0, 1, 0),
                fov: float = 40.0) -> Camera:
    """A pinhole camera at `position` looking at `target`; `fov` is vertical, in degrees."""
    c = Camera()
    c.position, c.target, c.up, c.fov = tuple(map(float, position)), tuple(map(float, target)), \
        tuple(map(float, up)), float(fov)
    return c


def _sets(keys: Mapping[str, object] | None) -> list[str]:
    out = []
    for k, v in (keys or {}).items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        out.append(f"{k}={v}")
    return out


class Scene:
    """A scene loaded once: a built-in name, a .obj/.gltf/.glb/.json file, or JSON scene text (a
    string starting with '{'), with its `scene.*` keys. `width`/`height` (default: the scene
    camera's), `fps` and `aov` are the render settings every Renderer of this scene uses."""

    def __init__(self, source: str | Path, *, keys: Mapping[str, object] | None = None, width: int = -1,
                 height: int = -1, fps: float = 30.0, aov: str = "full"):
        self.keys = dict(keys or {})
        self._handle = _core.load_scene(str(source), _sets(self.keys))
        cam = self._handle.camera
        self.width = int(width) if width != -1 else cam.width
        self.height = int(height) if height != -1 else cam.height
        self.fps, self.aov = float(fps), str(aov)

    name = property(lambda self: self._handle.name)
    source = property(lambda self: self._handle.source)
    triangles = property(lambda self: self._handle.triangles)
    animated = property(lambda self: self._handle.animated)
    load_ms = property(lambda self: self._handle.load_ms)

    @property
    def camera(self) -> Camera:
        """The scene's own camera (its resolution is the scene file's, not necessarily this Scene's)."""
        return self._handle.camera

    def _args(self, seed: int) -> dict:
        return dict(seed=int(seed), width=self.width, height=self.height, fps=self.fps, aov=self.aov)


class Renderer:
    """One method on one scene, rendered frame by frame, as `restir render` does.

    `method` is a `--method` name (see methods()); `keys` the method's `--set` keys. Each
    render() continues the frame sequence: temporal reuse sees the previous frame. `camera`
    None follows the scene's camera (its path, or `camera.orbit`); a Camera holds still until
    changed. restart_accumulation() starts the accumulated image over and keeps the estimator's
    history (what a viewer does when the camera moves). Not safe to call from two threads at once.
    """

    def __init__(self, scene: Scene, method: str = "restir", *, keys: Mapping[str, object] | None = None,
                 spp: int = 1, seed: int = 1):
        self.scene, self.method, self.keys, self.seed = scene, method, dict(keys or {}), int(seed)
        self._r = _core.Renderer(scene._handle, method, _sets(self.keys), int(spp), **scene._args(seed))
        self.last = None

    def render(self, frames: int = 1) -> dict:
        """Renders `frames` more frames; returns the last one's report: frame (1-based), ms,
        stages (ms per stage) and accumulated (frames in the accumulated image)."""
        self.last = self._r.render(int(frames))
        return self.last

    @property
    def camera(self) -> Camera | None:
        return self._r.camera

    @camera.setter
    def camera(self, camera: Camera | None) -> None:
        self._r.camera = camera

    def scene_camera(self, frame: int = 1) -> Camera:
        """The scene's camera of 1-based `frame` at this renderer's resolution."""
        return self._r.scene_camera(int(frame) - 1)

    def restart_accumulation(self) -> None:
        self._r.restart_accumulation()

    @property
    def frames(self) -> int:
        """Frames rendered so far."""
        return self._r.frames

    @property
    def accumulated_frames(self) -> int:
        """Frames in the accumulated image."""
        return self._r.accumulated_frames

    @property
    def stages(self) -> dict:
        """Milliseconds per stage of the last frame ({} before the first)."""
        return dict(self.last["stages"]) if self.last else {}

    def image(self) -> np.ndarray:
        """The last frame's own image, (height, width, 3) float32 linear radiance."""
        return self._r.image()

    def accumulated(self) -> np.ndarray:
        """The mean of the frames since the last restart, (height, width, 3) float32."""
        return self._r.accumulated()

    def display(self, exposure: float = 0.0) -> np.ndarray:
        """The accumulated image for display: (height, width, 3) uint8 sRGB after `exposure` stops
        (a fast preview encoding; saved PNGs use the exact one)."""
        return self._r.display(float(exposure))

    def json(self) -> dict:
        """The run JSON of what has been rendered (the keys `restir render` writes, less frames)."""
        return json.loads(self._r.json())

    def save(self, path: str | Path, exposure: float = 0.0, extra: Mapping | None = None) -> list[Path]:
        """Writes the accumulated image as PATH (.exr), its PNG preview and its JSON (with
        `extra` under "viewer"); returns the three paths."""
        p = Path(path)
        if p.suffix != ".exr":
            raise InputError(f"{path}: expected a path ending in .exr")
        if not p.parent.is_dir():
            raise InputError(f"{path}: directory {p.parent} does not exist")
        stem = str(p.with_suffix(""))
        self._r.save(stem, float(exposure), json.dumps(dict(extra)) if extra else "")
        return [p, p.with_suffix(".png"), p.with_suffix(".json")]


def reference(scene: Scene, *, camera: Camera | None = None, frame: int = 1, spp: int = 0, rel_err: float = 0.0,
              batch: int = 16, seed: int = 1, keys: Mapping[str, object] | None = None):
    """The unbiased MIS reference (as `restir reference`) of 1-based `frame`'s pose through
    `camera` (default: the scene's camera of that frame): up to `spp` samples per pixel (0: 1024,
    or 65536 with rel_err), stopping once the relative standard error is below `rel_err`.
    Returns (image, samples per pixel, relative standard error); releases the GIL."""
    max_spp = spp if spp > 0 else (65536 if rel_err > 0 else 1024)
    return _core.reference(scene._handle, _sets(keys), camera, int(frame), int(max_spp), float(rel_err), int(batch),
                           **scene._args(seed))
