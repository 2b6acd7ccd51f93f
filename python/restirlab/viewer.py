"""restir-view: watch a method render live in the browser, or two side by side.

A local web server (loopback by default) and one page (viewer.html). One render thread owns the
renderers (restirlab.Renderer is not thread-safe): it renders frame after frame of each shown
view with the shared camera, restarting the accumulation when the camera moves while temporal
reuse goes on, and runs the page's requests (method changes, reference, save) between frames.
The HTTP threads only read what it published.

    restir-view city --width 480 --height 270
    restir-view mess --method restir-bvh --set bvh.mode=adaptive --split restir
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import queue
import sys
import threading
import time
import webbrowser
from concurrent.futures import Future
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlparse

import numpy as np

import restirlab

PAGE = Path(__file__).with_name("viewer.html")


# --- camera -------------------------------------------------------------------------------------

def _norm(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


@dataclass
class OrbitCamera:
    """The page's camera: a target, a distance and two angles about the scene camera's up."""
    target: np.ndarray
    distance: float
    yaw: float
    pitch: float
    up: np.ndarray
    fov: float
    e1: np.ndarray = field(default=None)  # basis of the plane normal to `up`
    e2: np.ndarray = field(default=None)

    @staticmethod
    def from_camera(c: restirlab.Camera) -> "OrbitCamera":
        up = _norm(np.array(c.up, float))
        pos, tgt = np.array(c.position, float), np.array(c.target, float)
        off = pos - tgt
        d = float(np.linalg.norm(off)) or 1.0
        helper = np.array([1.0, 0, 0]) if abs(up[0]) < 0.9 else np.array([0, 0, 1.0])
        e1 = _norm(np.cross(up, helper))
        e2 = np.cross(e1, up)
        yaw = math.atan2(float(off @ e1), float(off @ e2))
        pitch = math.asin(max(-1.0, min(1.0, float(off @ up) / d)))
        return OrbitCamera(tgt, d, yaw, pitch, up, float(c.fov), e1, e2)

    def offset(self) -> np.ndarray:
        cp = math.cos(self.pitch)
        return self.distance * (cp * math.sin(self.yaw) * self.e1 + cp * math.cos(self.yaw) * self.e2 +
                                math.sin(self.pitch) * self.up)

    def position(self) -> np.ndarray:
        return self.target + self.offset()

    def basis(self):
        fwd = _norm(-self.offset())
        right = _norm(np.cross(fwd, self.up))
        return fwd, right, np.cross(right, fwd)

    def camera(self) -> restirlab.Camera:
        return restirlab.make_camera(self.position(), self.target, self.up, self.fov)

    def as_dict(self) -> dict:
        return {"position": [round(float(x), 6) for x in self.position()],
                "target": [round(float(x), 6) for x in self.target],
                "up": [float(x) for x in self.up], "fov": self.fov}

    def apply(self, move: dict) -> None:
        """orbit [dx, dy] / pan [dx, dy] in pixels, zoom (wheel units), fly [forward, right, up]
        in steps of 2% of the distance."""
        if "orbit" in move:
            dx, dy = map(float, move["orbit"])
            self.yaw -= dx * 0.005
            self.pitch = max(-1.55, min(1.55, self.pitch + dy * 0.005))
        if "pan" in move:
            dx, dy = map(float, move["pan"])
            _, right, up = self.basis()
            s = self.distance * 0.0015
            self.target = self.target - right * dx * s + up * dy * s
        if "zoom" in move:
            self.distance = max(1e-3, self.distance * math.exp(float(move["zoom"]) * 0.001))
        if "fly" in move:
            f, r, u = map(float, move["fly"])
            fwd, right, up = self.basis()
            self.target = self.target + (fwd * f + right * r + self.up * u) * self.distance * 0.02


def camera_dict(c: restirlab.Camera) -> dict:
    """A camera's exact values (float32 as Python floats: a JSON round trip keeps every bit)."""
    return {"position": list(c.position), "target": list(c.target), "up": list(c.up), "fov": c.fov}


def replay(scene: restirlab.Scene, saved: dict) -> restirlab.Renderer:
    """Renders again what a view saved (the "viewer" part of its JSON): the same method, keys and
    seed, each camera of camera_history from the frame it was set on, the accumulation restarted
    there. The renderer's accumulated() is then the saved image, bit for bit."""
    r = restirlab.Renderer(scene, saved["method"], keys=saved["keys"], seed=saved["seed"])
    for h in saved["camera_history"]:
        if h["frame"] > r.frames:
            r.render(h["frame"] - r.frames)
        r.camera = restirlab.make_camera(h["position"], h["target"], h["up"], h["fov"])
        r.restart_accumulation()
    if saved["frames"] > r.frames:
        r.render(saved["frames"] - r.frames)
    return r


# --- views --------------------------------------------------------------------------------------

def false_colour(err: np.ndarray, scale: float) -> np.ndarray:
    """|error| per pixel (mean over channels) through a colour ramp, `scale` mapping to the top."""
    e = np.clip(err.mean(axis=2) / max(scale, 1e-12), 0.0, 1.0)
    try:
        from matplotlib import colormaps
        rgb = colormaps["inferno"](e)[..., :3]
    except ImportError:  # a plain ramp without matplotlib
        rgb = np.stack([e, e ** 2, e ** 4], axis=-1)
    return (rgb * 255 + 0.5).astype(np.uint8)


def encode(rgb8: np.ndarray, fmt: str) -> bytes:
    from PIL import Image
    buf = io.BytesIO()
    if fmt == "jpeg":
        Image.fromarray(rgb8).save(buf, "JPEG", quality=90)
    else:
        Image.fromarray(rgb8).save(buf, "PNG")
    return buf.getvalue()


@dataclass
class View:
    method: str
    keys: dict
    renderer: restirlab.Renderer | None = None
    cam_version: int = -1
    frame_id: int = 0
    # The accumulated image, 8-bit sRGB, of frame display_id: made only when a page asks
    # (`wanted`), so frames nobody shows cost nothing to convert.
    display: np.ndarray | None = None
    display_id: int = -1
    wanted: bool = False
    image: np.ndarray | None = None  # accumulated, linear: only while a reference matches the camera
    report: dict | None = None
    rmse: float | None = None
    error: str = ""
    jpeg: tuple = (-1, b"")  # (frame_id, bytes): encoded on request, once per frame
    times: list = field(default_factory=list)  # every frame's ms, for the benchmark
    # The cameras this renderer was given: (frames rendered before, the camera's exact values).
    history: list = field(default_factory=list)


def parse_keys(text: str | dict) -> dict:
    """'a=1 b=2' (spaces or commas) or a dict to {key: value}."""
    if isinstance(text, dict):
        return {str(k): str(v) for k, v in text.items() if str(v) != ""}
    keys = {}
    for item in str(text).replace(",", " ").split():
        if "=" not in item:
            raise restirlab.InputError(f"key '{item}': expected KEY=VALUE")
        k, v = item.split("=", 1)
        keys[k] = v
    return keys


class Viewer:
    """The state the page sees, and the render thread that owns the renderers."""

    def __init__(self, scene: restirlab.Scene, views: list[View], out_dir: Path, exposure: float = 0.0,
                 seed: int = 1, reference: np.ndarray | None = None):
        self.scene, self.views, self.out_dir, self.exposure, self.seed = scene, views, out_dir, exposure, seed
        self.home = OrbitCamera.from_camera(scene.camera)
        self.cam = OrbitCamera.from_camera(scene.camera)
        self.cam_version = 0
        self.split = len(views) > 1
        self.divider = 0.5
        self.overlay = "none"  # none | error
        self.reference = reference  # linear image, for the camera below
        self.reference_camera = self.home.as_dict() if reference is not None else None
        self.status = ""
        self.display_fps = 10.0  # the most frames a second the page shows (0: every frame)
        self.lock = threading.Condition()
        self.tasks: queue.Queue = queue.Queue()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="restir-view render", daemon=True)

    # The render thread ---------------------------------------------------------------------

    def start(self) -> None:
        self.thread.start()

    def call(self, fn, timeout: float = 600):
        """Runs fn() on the render thread between frames; returns its result or raises its error."""
        fut: Future = Future()
        self.tasks.put((fn, fut))
        return fut.result(timeout)

    def _make(self, v: View) -> None:
        try:
            v.renderer, v.error = restirlab.Renderer(self.scene, v.method, keys=v.keys, seed=self.seed), ""
        except restirlab.InputError as e:
            v.renderer, v.error = None, str(e)
        v.history = []

    def _reference_matches(self) -> bool:
        return self.reference is not None and self.reference_camera == self.cam.as_dict()

    def _run(self) -> None:
        for v in self.views:
            self._make(v)
        while not self.stop.is_set():
            while True:
                try:
                    fn, fut = self.tasks.get_nowait()
                except queue.Empty:
                    break
                try:
                    fut.set_result(fn())
                except Exception as e:  # handed to the caller, which answers the page
                    fut.set_exception(e)
            with self.lock:
                version, cam, ref_ok = self.cam_version, self.cam.camera(), self._reference_matches()
                active = self.views[:2] if self.split else self.views[:1]
            drew = False
            for v in active:
                if v.renderer is None:
                    continue
                if v.cam_version != version:
                    v.renderer.camera = cam
                    v.renderer.restart_accumulation()
                    v.cam_version = version
                    v.history.append({"frame": v.renderer.frames, **camera_dict(cam)})
                rep = v.renderer.render(1)
                shown = v.renderer.display(self.exposure) if v.wanted else None
                img, rmse = None, None
                if ref_ok:
                    img = v.renderer.accumulated()
                    rmse = float(np.sqrt(np.mean((img.astype(np.float64) - self.reference) ** 2)))
                with self.lock:
                    v.image, v.report, v.rmse = img, rep, rmse
                    v.times.append(rep["ms"])
                    v.frame_id += 1
                    if shown is not None:
                        v.display, v.display_id, v.wanted = shown, v.frame_id, False
                    self.lock.notify_all()
                drew = True
            if not drew:
                time.sleep(0.05)

    # What the HTTP threads call ------------------------------------------------------------

    def state(self) -> dict:
        with self.lock:
            views = []
            for v in self.views:
                views.append({"method": v.method, "keys": v.keys, "frame_id": v.frame_id, "error": v.error,
                              "frames": (v.report or {}).get("frame", 0),  # never a call into a renderer here
                              "accumulated": (v.report or {}).get("accumulated", 0),
                              "ms": (v.report or {}).get("ms"), "stages": (v.report or {}).get("stages", {}),
                              "rmse": v.rmse})
            return {"scene": {"name": self.scene.name, "width": self.scene.width, "height": self.scene.height,
                              "triangles": self.scene.triangles},
                    "simd": restirlab.simd_target(), "methods": restirlab.methods(), "views": views,
                    "split": self.split, "divider": self.divider, "overlay": self.overlay,
                    "camera": self.cam.as_dict(), "camera_version": self.cam_version,
                    "reference": self.reference is not None, "reference_matches": self._reference_matches(),
                    "exposure": self.exposure, "status": self.status, "display_fps": self.display_fps}

    def move(self, m: dict) -> dict:
        with self.lock:
            if m.get("reset"):
                self.cam = OrbitCamera.from_camera(self.scene.camera)
            else:
                self.cam.apply(m)
            self.cam_version += 1
            return self.cam.as_dict()

    def frame(self, i: int, after: int, kind: str, timeout: float = 2.0) -> tuple[int, bytes] | None:
        """The view's latest image (a JPEG, or the false-colour error PNG) newer than `after`,
        waiting up to `timeout` for one."""
        if not 0 <= i < len(self.views):
            raise restirlab.InputError(f"view {i}: there are {len(self.views)}")
        v = self.views[i]
        with self.lock:
            if kind == "error":
                self.lock.wait_for(lambda: v.frame_id > after and v.image is not None, timeout)
                fid, img, ref = v.frame_id, v.image, self.reference
                if fid <= after or img is None or not self._reference_matches():
                    return None
            else:
                v.wanted = True  # the render thread converts its next frame
                self.lock.wait_for(lambda: v.display_id > after, timeout)
                fid, shown = v.display_id, v.display
                if fid <= after or shown is None:
                    return None
                if v.jpeg[0] == fid:
                    return fid, v.jpeg[1]
        if kind == "error":
            err = np.abs(img - ref)
            return fid, encode(false_colour(err, float(np.percentile(err, 99)) or 1.0), "png")
        data = encode(shown, "jpeg")
        with self.lock:
            v.jpeg = (fid, data)
        return fid, data

    def configure(self, body: dict) -> dict:
        with self.lock:
            if "split" in body:
                self.split = bool(body["split"])
            if "divider" in body:
                self.divider = min(1.0, max(0.0, float(body["divider"])))
            if "overlay" in body:
                if body["overlay"] not in ("none", "error"):
                    raise restirlab.InputError(f"overlay {body['overlay']}: expected none or error")
                self.overlay = body["overlay"]
            if "exposure" in body:
                self.exposure = float(body["exposure"])  # from the next frame on
        if "view" in body:
            i = int(body["view"])
            if not 0 <= i < 2:
                raise restirlab.InputError(f"view {i}: expected 0 or 1")
            method = body.get("method", self.views[i].method if i < len(self.views) else "restir")
            if method not in restirlab.methods():
                raise restirlab.InputError(f"method {method}: expected one of {', '.join(restirlab.methods())}")
            keys = parse_keys(body.get("keys", {}))

            def remake():
                # A bad method or key is refused and the view keeps what it had.
                renderer = restirlab.Renderer(self.scene, method, keys=keys, seed=self.seed)
                with self.lock:
                    v = self.views[i]
                    v.method, v.keys, v.renderer, v.error = method, keys, renderer, ""
                    v.cam_version, v.display, v.display_id, v.image, v.report, v.rmse = -1, None, -1, None, None, None
                    v.history, v.times = [], []

            self.call(remake)
        return self.state()

    def compute_reference(self, spp: int) -> dict:
        def run():
            self.status = f"computing the reference ({spp} spp)"
            cam = self.cam.camera()
            try:
                img, n, err = restirlab.reference(self.scene, camera=cam, spp=spp, seed=self.seed + 1000)
            finally:
                self.status = ""
            with self.lock:
                self.reference, self.reference_camera = img, self.cam.as_dict()
            return {"spp": n, "rel_err": err}

        return self.call(run)

    def save(self, i: int) -> dict:
        if not 0 <= i < len(self.views):
            raise restirlab.InputError(f"view {i}: there are {len(self.views)}")
        v = self.views[i]

        def run():
            if v.renderer is None:
                raise restirlab.InputError(f"view {i} has no renderer: {v.error}")
            self.out_dir.mkdir(parents=True, exist_ok=True)
            stamp = time.strftime("%Y%m%d-%H%M%S")
            base = self.out_dir / f"{self.scene.name}_{v.method}_{stamp}_{v.renderer.frames:05d}.exr"
            extra = {"camera": self.cam.as_dict(), "method": v.method, "keys": v.keys, "seed": self.seed,
                     "exposure": self.exposure, "accumulated_frames": v.renderer.accumulated_frames,
                     "frames": v.renderer.frames, "camera_history": v.history}
            if self._reference_matches():
                extra["rmse"] = float(np.sqrt(np.mean((v.renderer.accumulated().astype(np.float64)
                                                       - self.reference) ** 2)))
            paths = v.renderer.save(base, self.exposure, extra)
            return {"files": [str(p) for p in paths]}

        return self.call(run)


# --- HTTP ---------------------------------------------------------------------------------------

class Handler(BaseHTTPRequestHandler):
    viewer: Viewer  # set on the subclass made by serve()

    def log_message(self, fmt, *args):  # quiet: the page polls many times a second
        pass

    def _send(self, code: int, body: bytes, ctype: str, headers: dict | None = None):
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for k, val in (headers or {}).items():
            self.send_header(k, val)
        self.end_headers()
        self.wfile.write(body)

    def _json(self, obj, code: int = 200):
        self._send(code, json.dumps(obj).encode(), "application/json")

    def _guard(self, fn):
        try:
            fn()
        except (restirlab.InputError, ValueError, KeyError, TypeError) as e:
            self._json({"error": str(e)}, 400)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def do_GET(self):
        self._guard(self._get)

    def do_POST(self):
        self._guard(self._post)

    def _get(self):
        url = urlparse(self.path)
        q = parse_qs(url.query)
        if url.path in ("/", "/index.html"):
            self._send(200, PAGE.read_bytes(), "text/html; charset=utf-8")
        elif url.path == "/api/state":
            self._json(self.viewer.state())
        elif url.path.startswith("/api/frame/") or url.path.startswith("/api/error/"):
            kind = "error" if url.path.startswith("/api/error/") else "frame"
            i = int(url.path.rsplit("/", 1)[1].split(".")[0])
            got = self.viewer.frame(i, int(q.get("after", ["-1"])[0]), kind)
            if got is None:
                self._send(204, b"", "text/plain")
            else:
                fid, data = got
                self._send(200, data, "image/png" if kind == "error" else "image/jpeg", {"X-Frame-Id": str(fid)})
        else:
            self._json({"error": f"no such path {url.path}"}, 404)

    def _post(self):
        n = int(self.headers.get("Content-Length") or 0)
        body = json.loads(self.rfile.read(n) or b"{}")
        path = urlparse(self.path).path
        if path == "/api/camera":
            self._json({"camera": self.viewer.move(body)})
        elif path == "/api/config":
            self._json(self.viewer.configure(body))
        elif path == "/api/reference":
            self._json(self.viewer.compute_reference(int(body.get("spp", 128))))
        elif path == "/api/save":
            self._json(self.viewer.save(int(body.get("view", 0))))
        else:
            self._json({"error": f"no such path {path}"}, 404)


def serve(viewer: Viewer, host: str = "127.0.0.1", port: int = 8123) -> ThreadingHTTPServer:
    """Starts the render thread and an HTTP server (not yet serving: call serve_forever)."""
    handler = type("ViewerHandler", (Handler,), {"viewer": viewer})
    httpd = ThreadingHTTPServer((host, port), handler)
    httpd.daemon_threads = True
    viewer.start()
    return httpd


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="restir-view",
        description="Watch a method render live in the browser (one page, served on this machine): orbit with "
                    "the mouse, fly with WASD, compare two methods side by side, see the error against a "
                    "reference, save the image as EXR/PNG/JSON.")
    ap.add_argument("scene", help="built-in scene name, a .obj/.gltf/.glb/.json file, or JSON scene text")
    ap.add_argument("--method", default="restir", help="method of the (left) view (default restir)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a key of the left view's method, or of the scene (scene.*); repeatable")
    ap.add_argument("--split", metavar="METHOD", help="start with the split view, METHOD on the right")
    ap.add_argument("--split-set", action="append", default=[], metavar="KEY=VALUE", help="a key of the right view")
    ap.add_argument("--width", type=int, default=480, help="image width (default 480)")
    ap.add_argument("--height", type=int, default=270, help="image height (default 270)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=0, help="render threads (0: all cores)")
    ap.add_argument("--exposure", type=float, default=0.0, help="display exposure in stops")
    ap.add_argument("--display-fps", type=float, default=10.0,
                    help="the most frames a second the page shows (default 10; 0: every frame rendered). Rendering "
                         "goes on at full speed; showing every frame costs the browser more of the CPU")
    ap.add_argument("--reference", metavar="REF.exr", help="a reference of the scene's camera (restir reference)")
    ap.add_argument("--out", default="out/view", help="folder the page's Save writes to (default out/view)")
    ap.add_argument("--host", default="127.0.0.1",
                    help="address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 opens it to the network)")
    ap.add_argument("--port", type=int, default=8123, help="port (default 8123; 0 picks a free one)")
    ap.add_argument("--open", action="store_true", help="open the page in the default browser")
    return ap


def split_sets(items: list[str]) -> tuple[dict, dict]:
    """--set KEY=VALUE items to (scene.* keys, method keys)."""
    scene, method = {}, {}
    for item in items:
        for k, v in parse_keys(item).items():
            (scene if k.startswith("scene.") else method)[k] = v
    return scene, method


@contextlib.contextmanager
def running(viewer: Viewer, host: str = "127.0.0.1", port: int = 0):
    """The viewer served from a background thread (tests, benchmarks): yields its URL, then
    stops the server and the render thread."""
    httpd = serve(viewer, host, port)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        yield f"http://{host}:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        viewer.stop.set()
        viewer.thread.join(30)
        httpd.server_close()


def main(argv: list[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    try:
        scene_sets, method_keys = split_sets(a.set)
        restirlab.set_threads(a.threads)
        print(f"restir-view: loading {a.scene}", file=sys.stderr)
        scene = restirlab.Scene(a.scene, keys=scene_sets, width=a.width, height=a.height)
        views = [View(a.method, method_keys)]
        views.append(View(a.split or "restir", parse_keys(" ".join(a.split_set))))
        reference = None
        if a.reference:
            from restir_study.exr import read_exr  # the study's EXR reader
            reference = read_exr(a.reference).astype(np.float64)
            if reference.shape[:2] != (scene.height, scene.width):
                raise restirlab.InputError(f"{a.reference}: {reference.shape[1]}x{reference.shape[0]}, the view "
                                           f"{scene.width}x{scene.height}")
        # Probe both methods before serving: a bad key is an error here, not on the page.
        for v in views:
            restirlab.Renderer(scene, v.method, keys=v.keys, seed=a.seed)
        viewer = Viewer(scene, views, Path(a.out), a.exposure, a.seed, reference)
        viewer.split = a.split is not None
        viewer.display_fps = max(0.0, a.display_fps)
        httpd = serve(viewer, a.host, a.port)
    except (restirlab.InputError, OSError) as e:
        print(f"restir-view: error: {e}", file=sys.stderr)
        return 2
    url = f"http://{a.host if a.host != '0.0.0.0' else '127.0.0.1'}:{httpd.server_address[1]}/"
    print(f"restir-view: serving {scene.name} on {url} (Ctrl-C stops)", file=sys.stderr, flush=True)
    if a.open:
        webbrowser.open(url)
    try:
        httpd.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop.set()
        httpd.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
