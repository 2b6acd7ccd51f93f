"""Plans and runs the study's renders with the `restir` binary.

Every command runs with the study's output folder (results/<preset>) as its working directory
and names its files relative to it, so a results folder can be moved (with its refcache beside
it) and still resumes. A run is *complete* when its OUT.json exists and the command recorded
in it equals the planned one (argv[0], the binary's path, is not compared); complete runs are
skipped. The renderer writes every file through a temporary name and renames it, OUT.json
last, so a run interrupted by Ctrl-C leaves no OUT.json and is rendered again next time; a
stale OUT.json is removed before its run starts again. Every command executed is appended to
results/<preset>/commands.txt.

References are cached in <refcache>/<key>/ref.exr (default refcache: the results folder's
sibling `refcache`), key = sha256 of the scene's content hash and source (from a tiny probe
render's JSON, run with the same scene keys), the resolution, the scene-level keys (scene.*,
film.jitter, camera.orbit) and the reference parameters (spp, rel_err, seed, batch). Another
scene.seed or scene.emitters changes the content hash and so the key.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import shlex
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from .presets import MITSUBA, Preset, Variant, fmt_value, slugify

__all__ = ["StudyError", "Run", "SceneInstance", "Study", "find_binary", "repo_root", "load_json"]


class StudyError(RuntimeError):
    pass


def repo_root() -> Path:
    return Path(__file__).resolve().parents[2]


def find_binary(path: str | None = None) -> Path:
    """--restir PATH, else $RESTIR_BIN, else build/restir under the repository root."""
    cand = path or os.environ.get("RESTIR_BIN") or str(repo_root() / "build" / "restir")
    p = Path(cand).expanduser()
    if not p.is_absolute():
        p = (Path.cwd() / p).resolve()
    if not (p.is_file() and os.access(p, os.X_OK)):
        raise StudyError(f"restir binary not found or not executable: {p} (use --restir PATH or RESTIR_BIN)")
    return p


def load_json(path: Path) -> dict | None:
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def sha(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


@dataclass
class SceneInstance:
    """One scene with its scene-level keys (a sweep over a scene key makes several)."""
    name: str
    sets: dict                       # scene-level keys given by the user (scene.*, film.*, camera.*)
    label: str
    probe: dict = field(default_factory=dict)
    ref_key: str = ""
    ref_path: Path | None = None     # absolute REF.exr; dynamic presets: REF_{frame}.exr, one per frame
    frames: int = 1                  # dynamic presets: the frames with a reference each

    def ref_of(self, frame: int) -> Path:
        """The reference of a 1-based frame (the one reference of a static scene)."""
        return Path(str(self.ref_path).replace("{frame}", str(frame)))

    @property
    def final_ref_path(self) -> Path:
        """The reference the final image is measured against: the last frame's when moving."""
        return self.ref_of(self.frames)

    @property
    def slug(self) -> str:
        return slugify(self.label)


@dataclass
class Run:
    scene: SceneInstance
    variant: Variant
    kind: str                        # "main", "bias", "first" (frame 1 alone, more seeds) or "bvh"
    label: str                       # variant label plus swept values
    sets: dict                       # every --set key=value of the command, in order
    sweep: dict                      # swept method key -> value (strings)
    frames: int
    out: Path                        # absolute OUT.exr
    save_frames: tuple[int, ...] = ()
    seed: int = 1                    # --seed of the render

    @property
    def json_path(self) -> Path:
        return self.out.with_suffix(".json")

    def frame_path(self, frame: int, ext: str = ".exr") -> Path:
        return self.out.with_name(f"{self.out.stem}_f{frame:04d}{ext}")

    def key(self) -> tuple:
        return (self.scene.label, self.kind, self.label, self.seed)


def parse_user_sets(items) -> dict[str, list[str]]:
    """['bvh.threshold=0.001,0.01', 'reuse.k=4'] -> {'bvh.threshold': ['0.001', '0.01'], 'reuse.k': ['4']}"""
    out: dict[str, list[str]] = {}
    for item in items or []:
        if "=" not in item:
            raise StudyError(f"--set {item}: expected KEY=VALUE[,VALUE...]")
        k, v = item.split("=", 1)
        k = k.strip()
        vals = [x.strip() for x in v.split(",") if x.strip() != ""]
        if not k or not vals:
            raise StudyError(f"--set {item}: expected KEY=VALUE[,VALUE...]")
        out.setdefault(k, [])
        out[k].extend(x for x in vals if x not in out[k])
    return out


class Study:
    def __init__(self, preset: Preset, out: Path, binary: Path, user_sets: dict[str, list[str]] | None = None,
                 variants: tuple[Variant, ...] | None = None, refcache: Path | None = None,
                 progress: bool = True, log=None, ray: str | None = None):
        self.preset = preset
        self.out = Path(out).resolve()
        self.binary = Path(binary).resolve()
        self.user_sets = dict(user_sets or {})
        self.variants = tuple(variants if variants is not None else preset.variants)
        self.refcache = Path(refcache).resolve() if refcache else self.out.parent / "refcache"
        self.progress = progress
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.executed: list[list[str]] = []
        self._log_lock = threading.Lock()  # execute() from run_parallel's threads
        self.ray_address = ray  # None: run here; "" or an address: on a Ray cluster (cluster.py)
        self.skipped = 0
        self._method_keys: dict[str, set] = {}
        self._scene_defaults: dict[str, dict] = {}
        self.scenes: list[SceneInstance] = []
        self.runs: list[Run] = []
        self.out.mkdir(parents=True, exist_ok=True)
        self.refcache.mkdir(parents=True, exist_ok=True)
        (self.refcache / "probes").mkdir(exist_ok=True)

    # ---- commands ---------------------------------------------------------------------------
    def rel(self, p: Path) -> str:
        return os.path.relpath(p, self.out)

    def execute(self, cmd: list[str], what: str) -> None:
        line = shlex.join([str(c) for c in cmd])
        with self._log_lock, open(self.out / "commands.txt", "a") as f:
            f.write(line + "\n")
            self.executed.append(cmd)
        t0 = time.perf_counter()
        proc = subprocess.run([str(c) for c in cmd], cwd=self.out, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
        if proc.returncode != 0:
            raise StudyError(f"{what} failed (exit {proc.returncode}): {line}\n{proc.stderr.strip()}")
        self.last_seconds = time.perf_counter() - t0

    @staticmethod
    def is_complete(json_path: Path, cmd: list[str]) -> bool:
        j = load_json(json_path)
        return bool(j) and [str(c) for c in j.get("command", [])][1:] == [str(c) for c in cmd][1:]

    @staticmethod
    def set_args(sets: dict) -> list[str]:
        args: list[str] = []
        for k, v in sets.items():
            args += ["--set", f"{k}={v}"]
        return args

    # ---- probes -----------------------------------------------------------------------------
    def _probe(self, scene: str, method: str, sets: dict) -> dict:
        name = f"{slugify(scene)}-{method}-{sha([scene, method, sets])}"
        out = self.refcache / "probes" / f"{name}.exr"
        cmd = [str(self.binary), "render", scene, "--method", method, "--frames", "1", "--width", "8",
               "--height", "8", *self.set_args(sets), "--out", self.rel(out), "--quiet"]
        self.execute(cmd, f"probe {scene} {method}")
        j = load_json(out.with_suffix(".json"))
        if not j:
            raise StudyError(f"probe {scene} {method}: no JSON written")
        return j

    def method_keys(self, method: str) -> set:
        """The method's own keys (from a probe render on cornell, less the scene-level keys)."""
        if method not in self._method_keys:
            j = self._probe("cornell", method, {"film.jitter": "false"})
            scene_level = set(self.scene_defaults("cornell"))
            self._method_keys[method] = set(j["params"]) - scene_level
        return self._method_keys[method]

    def scene_defaults(self, scene: str) -> dict:
        """Scene-level keys (scene.*, film.*, camera.*) with their defaults, from a power probe."""
        if scene not in self._scene_defaults:
            self._scene_defaults[scene] = dict(self._probe(scene, "power", {})["params"])
        return self._scene_defaults[scene]

    # ---- planning ---------------------------------------------------------------------------
    def plan(self) -> list[Run]:
        p = self.preset
        if any(v.method == MITSUBA.method for v in self.variants) and p.aov != "reflected":
            raise StudyError(f"{MITSUBA.label} renders reflected light only (hide_emitters): use --preset peer "
                             "(or peer-tiny), whose renders and references are reflected light only too")
        methods = sorted({v.method for v in self.variants if v.method != MITSUBA.method} |
                         ({"restir-bvh"} if self.wants_bvh() else set()))
        mkeys = {m: self.method_keys(m) for m in methods}
        mkeys[MITSUBA.method] = set()  # the peer takes no renderer keys
        all_method_keys = set().union(*mkeys.values()) if mkeys else set()
        scene_level_keys = set()
        for s in p.scenes:
            scene_level_keys |= set(self.scene_defaults(s))
        for k in self.user_sets:
            if k not in all_method_keys and k not in scene_level_keys:
                raise StudyError(f"--set {k}: no selected scene or method knows this key")
        # Scene instances: product over the user's scene-level keys.
        self.scenes = []
        for s in p.scenes:
            defaults = self.scene_defaults(s)
            skeys = [k for k in self.user_sets if k in defaults]
            base = {k: v for k, v in p.extra_sets if k in defaults}
            base.update(p.sets_of_scene(s))
            combos = itertools.product(*[self.user_sets[k] for k in skeys]) if skeys else [()]
            for combo in combos:
                sets = dict(base)
                sets.update(zip(skeys, combo))
                swept = [f"{k}={v}" for k, v in zip(skeys, combo) if len(self.user_sets[k]) > 1]
                label = s + (f"[{','.join(swept)}]" if swept else "")
                self.scenes.append(SceneInstance(s, sets, label, frames=p.frames if p.dynamic else 1))
        # Method sweeps: product over the user's method keys with several values.
        runs: list[Run] = []
        for inst in self.scenes:
            first = len(runs)
            for v in self.variants:
                keys = mkeys[v.method]
                fixed = self._method_sets(v, keys)
                sweep_keys = [k for k in self.user_sets if k in keys and len(self.user_sets[k]) > 1]
                combos = itertools.product(*[self.user_sets[k] for k in sweep_keys]) if sweep_keys else [()]
                for combo in combos:
                    sets = dict(inst.sets)
                    sets.update(fixed)
                    sets.update(zip(sweep_keys, combo))
                    sweep = dict(zip(sweep_keys, combo))
                    label = v.label + "".join(f" {k}={val}" for k, val in sweep.items())
                    for seed in self.seeds():
                        out = self.seed_dir(inst, "main", seed) / f"{slugify(label)}.exr"
                        runs.append(Run(inst, v, "main", label, sets, sweep, p.frames, out, (1,), seed))
                    # Frame 1 alone with the first-frame comparison's further seeds.
                    for seed in self.first_seeds():
                        out = self.seed_dir(inst, "first", seed) / f"{slugify(label)}.exr"
                        runs.append(Run(inst, v, "first", label, sets, sweep, 1, out, (), seed))
                # Bias: the unswept variant accumulated over bias_frames (the main run when it
                # has as many frames and no sweep), once per seed.
                if p.bias_frames > p.frames or sweep_keys:
                    sets = dict(inst.sets)
                    sets.update(fixed)
                    for seed in self.seeds():
                        out = self.seed_dir(inst, "bias", seed) / f"{v.slug}.exr"
                        runs.append(Run(inst, v, "bias", v.label, sets, {}, p.bias_frames, out, (), seed))
            if self.wants_bvh():
                keys = mkeys["restir-bvh"]
                bv = Variant("restir-bvh[truncated]", "restir-bvh", (("bvh.mode", "truncated"),))
                for boxes in ("simple", "visibility"):
                    sets = dict(inst.sets)
                    sets.update({k: val for k, val in self._method_sets(bv, keys).items() if k != "bvh.boxes"})
                    sets["bvh.boxes"] = boxes
                    out = self.out / "runs" / inst.slug / "bvh" / f"boxes_{boxes}.exr"
                    runs.append(Run(inst, bv, "bvh", f"restir-bvh[{boxes} boxes]", sets, {}, 1, out, (), p.seed))
            # A scene's runs seed by seed (every variant's first seed, then every second seed):
            # each variant's runs then lie minutes apart, and its frame cost (the median over
            # them) rides out a stretch of load on a shared machine.
            order = {seed: i for i, seed in enumerate(self.seeds() + self.first_seeds())}
            runs[first:] = sorted(runs[first:], key=lambda r: order.get(r.seed, 0))
        self.runs = runs
        return runs

    def seeds(self) -> list[int]:
        """The render seeds: the preset's first seed and the ones after it."""
        return [self.preset.seed + s for s in range(self.preset.seeds)]

    def first_seeds(self) -> list[int]:
        """The first-frame comparison's seeds beyond the main runs' (Preset.first_seeds; none
        with moving lights, whose frame 1 is one pose among many)."""
        if self.preset.dynamic:
            return []
        return [self.preset.seed + s for s in range(self.preset.seeds, self.preset.first_seeds)]

    def seed_dir(self, inst: SceneInstance, kind: str, seed: int) -> Path:
        """runs/<scene>/<kind>/ for the first seed, runs/<scene>/<kind>/seed<N>/ for the others."""
        d = self.out / "runs" / inst.slug / kind
        return d if seed == self.preset.seed else d / f"seed{seed}"

    def wants_bvh(self) -> bool:
        # Not with moving lights: visibility boxes need rays from every emitter each frame.
        return not self.preset.dynamic and any(v.method == "restir-bvh" for v in self.variants)

    def _method_sets(self, v: Variant, keys: set) -> dict:
        """Preset method keys, the variant's keys and the user's single-valued keys the method knows."""
        sets = {}
        for k, val in self.preset.extra_sets:
            if k in keys:
                sets[k] = val
        for k, val in self.preset.method_sets():
            if k in keys:
                sets[k] = val
        for k, val in v.sets:
            sets[k] = val
        for k, vals in self.user_sets.items():
            if k in keys and len(vals) == 1:
                sets[k] = vals[0]
        return sets

    def bias_runs(self, inst: SceneInstance, v: Variant) -> list[Run]:
        """The runs whose final images measure the variant's bias, one per seed (bias runs, or the
        main runs)."""
        runs = [r for r in self.runs if r.scene is inst and r.variant == v and r.kind == "bias"]
        return runs or [r for r in self.runs if r.scene is inst and r.variant == v and r.kind == "main" and not r.sweep]

    # ---- references -------------------------------------------------------------------------
    def reference_key(self, inst: SceneInstance) -> str:
        """Cache key of the scene instance's reference (probes the scene for its content hash)."""
        probe = self._probe(inst.name, "power", inst.sets)
        inst.probe = probe
        p = self.preset
        key_obj = {"scene": probe["scene"], "width": p.width, "height": p.height,
                   "sets": {k: str(v) for k, v in sorted(inst.sets.items())},
                   "params": {k: probe["params"][k] for k in sorted(probe["params"])},
                   "reference": p.reference_params()}
        if p.aov != "full":
            key_obj["aov"] = p.aov
        if p.dynamic:
            key_obj["frames"] = inst.frames
        inst.ref_key = sha(key_obj)
        d = self.refcache / inst.ref_key
        d.mkdir(parents=True, exist_ok=True)
        (d / "key.json").write_text(json.dumps(key_obj, indent=2, sort_keys=True) + "\n")
        inst.ref_path = d / ("ref_{frame}.exr" if p.dynamic else "ref.exr")
        return inst.ref_key

    def reference_command(self, inst: SceneInstance, frame: int = 1) -> list[str]:
        p = self.preset
        rp = p.reference_params()
        cmd = [str(self.binary), "reference", inst.name, "--width", str(p.width), "--height", str(p.height),
               "--seed", str(rp["seed"]), *self.set_args(inst.sets), "--spp", str(rp["spp"])]
        if rp["rel_err"]:
            cmd += ["--rel-err", fmt_value(rp["rel_err"]), "--batch", str(rp["batch"])]
        if p.dynamic:
            cmd += ["--frame", str(frame)]
        cmd += self.aov_args() + ["--out", self.rel(inst.ref_of(frame)), "--quiet"]
        return cmd

    def aov_args(self) -> list[str]:
        return ["--aov", self.preset.aov] if self.preset.aov != "full" else []

    # ---- the peer renderer ------------------------------------------------------------------
    def export_dir(self, inst: SceneInstance) -> Path:
        return inst.final_ref_path.parent / "export"

    def ensure_export(self, inst: SceneInstance) -> None:
        """`restir export` of the scene instance at the preset's size, for the Mitsuba peer."""
        p = self.preset
        d = self.export_dir(inst)
        cmd = [str(self.binary), "export", inst.name, "--width", str(p.width), "--height", str(p.height),
               *self.set_args(inst.sets), "--out", self.rel(d), "--quiet"]
        stamp = d / "command.json"
        if (d / "scene.json").is_file() and load_json(stamp) == [str(c) for c in cmd[1:]]:
            self.skipped += 1
            return
        self.execute(cmd, f"export {inst.label}")
        stamp.write_text(json.dumps([str(c) for c in cmd[1:]]) + "\n")

    def pending_references(self, inst: SceneInstance) -> list[tuple[list[str], str]]:
        """The reference commands of the scene instance still to run (one per frame when the
        lights move), with what they are; the complete ones count as skipped."""
        if not inst.ref_key:
            self.reference_key(inst)
        out = []
        for frame in range(1, inst.frames + 1):
            cmd = self.reference_command(inst, frame)
            path = inst.ref_of(frame)
            jp = path.with_suffix(".json")
            if self.is_complete(jp, cmd) and path.is_file():
                self.skipped += 1
                continue
            jp.unlink(missing_ok=True)
            self.log(f"reference {inst.label} -> {path}")
            out.append((cmd, f"reference {inst.label}" + (f" frame {frame}" if self.preset.dynamic else "")))
        return out

    def ensure_reference(self, inst: SceneInstance) -> None:
        for cmd, what in self.pending_references(inst):
            self.execute(cmd, what)

    # ---- runs -------------------------------------------------------------------------------
    def render_command(self, r: Run) -> list[str]:
        p = self.preset
        if r.variant.method == MITSUBA.method:
            cmd = [sys.executable, "-m", "restir_study.mitsuba_peer", self.rel(self.export_dir(r.scene)), "--frames",
                   str(r.frames), "--seed", str(r.seed), "--reference", self.rel(r.scene.final_ref_path)]
            if r.save_frames:
                cmd += ["--save-frames", ",".join(str(f) for f in r.save_frames)]
            return cmd + ["--out", self.rel(r.out)]
        cmd = [str(self.binary), "render", r.scene.name, "--method", r.variant.method, "--frames", str(r.frames),
               "--width", str(p.width), "--height", str(p.height), "--seed", str(r.seed), *self.set_args(r.sets),
               "--reference", self.rel(r.scene.ref_path), *self.aov_args()]
        if r.save_frames:
            cmd += ["--save-frames", ",".join(str(f) for f in r.save_frames)]
        if r.kind == "first":
            cmd += ["--threads", "1"]
        cmd += ["--out", self.rel(r.out), "--quiet"]
        return cmd

    def pending_run(self, r: Run) -> list[str] | None:
        """The command of `r` when it is still to run (None, counted as skipped, when complete)."""
        cmd = self.render_command(r)
        if self.is_complete(r.json_path, cmd) and r.out.is_file():
            self.skipped += 1
            return None
        r.out.parent.mkdir(parents=True, exist_ok=True)
        r.json_path.unlink(missing_ok=True)
        return cmd

    def run_parallel(self, runs: list[Run], step=lambda: None) -> int:
        """Renders the runs not complete yet, as many at once as the machine has cores, each on
        one thread (frame-1 runs: their times are not used, and most of a run is its one-thread
        set-up); `step` after each. Returns how many ran."""
        import concurrent.futures

        todo = []
        for r in runs:
            cmd = self.pending_run(r)
            if cmd is None:
                step()
            else:
                todo.append((cmd, f"{r.scene.label} {r.kind} {r.label} seed {r.seed}"))
        with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            for fut in concurrent.futures.as_completed([pool.submit(self.execute, cmd, what) for cmd, what in todo]):
                fut.result()
                step()
        return len(todo)

    def run_one(self, r: Run) -> bool:
        """Renders `r` unless complete; True when it ran."""
        cmd = self.pending_run(r)
        if cmd is None:
            return False
        self.execute(cmd, f"{r.scene.label} {r.kind} {r.label}")
        return True

    def run(self) -> dict:
        t0 = time.perf_counter()
        with open(self.out / "commands.txt", "a") as f:
            f.write(f"# restir-study preset={self.preset.name} {time.strftime('%Y-%m-%d %H:%M:%S')}; "
                    f"commands run in {self.out}" + (" (on Ray)" if self.ray_address is not None else "") + "\n")
        if not self.runs:
            self.plan()
        rendered = self._run_ray() if self.ray_address is not None else self._run_here()
        stats = {"rendered": rendered, "skipped": self.skipped, "commands": len(self.executed),
                 "seconds": time.perf_counter() - t0}
        return stats

    def _run_ray(self) -> int:
        """References first (every scene's at once), then the renders, as Ray tasks; exports and
        the Mitsuba peer here."""
        from tqdm import tqdm

        from .cluster import RayPool

        pool = RayPool(self.ray_address or None)

        def finish(cmd, what):
            def done(res):
                if res["returncode"] != 0:
                    raise StudyError(f"{what} failed on {res['node']} (exit {res['returncode']}): "
                                     f"{shlex.join(cmd)}\n{res['stderr'].strip()}")
                for rel, data in res["outputs"].items():
                    p = (self.out / rel).resolve()
                    p.parent.mkdir(parents=True, exist_ok=True)
                    tmp = p.with_name(p.name + ".ray-tmp")
                    tmp.write_bytes(data)
                    tmp.replace(p)
            return done

        def send(cmd, what, inputs=()):
            with open(self.out / "commands.txt", "a") as f:
                f.write(shlex.join([str(c) for c in cmd]) + "\n")
            self.executed.append(cmd)
            pool.submit(cmd, self.out, list(inputs), finish([str(c) for c in cmd], what))

        refs = [(inst, pending) for inst in self.scenes for pending in self.pending_references(inst)]
        for inst, (cmd, what) in refs:
            send(cmd, what)
        bar = tqdm(total=len(refs), desc="references (Ray)", unit="ref", disable=not self.progress)
        pool.wait_all(bar.update)
        bar.close()
        rendered, local = 0, []
        for inst in self.scenes:
            mine = [r for r in self.runs if r.scene is inst]
            if any(r.variant.method == MITSUBA.method for r in mine):
                self.ensure_export(inst)
            for r in mine:
                cmd = self.pending_run(r)
                if cmd is None:
                    continue
                rendered += 1
                what = f"{r.scene.label} {r.kind} {r.label}"
                if r.variant.method == MITSUBA.method:
                    local.append((cmd, what))
                else:
                    send(cmd, what, [inst.ref_of(f) for f in range(1, inst.frames + 1)])
        bar = tqdm(total=rendered, desc="runs (Ray)", unit="run", disable=not self.progress)
        for cmd, what in local:  # the peer runs here while the cluster renders
            self.execute(cmd, what)
            bar.update()
        pool.wait_all(bar.update)
        bar.close()
        return rendered

    def _run_here(self) -> int:
        from tqdm import tqdm

        rendered = 0
        scenes_bar = tqdm(self.scenes, desc="scenes", unit="scene", disable=not self.progress, position=0)
        for inst in scenes_bar:
            scenes_bar.set_postfix_str(inst.label)
            self.ensure_reference(inst)
            mine = [r for r in self.runs if r.scene is inst]
            if any(r.variant.method == MITSUBA.method for r in mine):
                self.ensure_export(inst)
            bar = tqdm(total=len(mine), desc=f"runs {inst.label}", unit="run", leave=False,
                       disable=not self.progress, position=1)
            for r in (r for r in mine if r.kind != "first"):
                bar.set_postfix_str(f"{r.kind} {r.label}")
                bar.update()
                rendered += self.run_one(r)
            first = [r for r in mine if r.kind == "first"]
            if first:
                bar.set_postfix_str(f"frame 1 of {len(first)} more seeds' runs")
                rendered += self.run_parallel(first, bar.update)
            bar.close()
        return rendered
