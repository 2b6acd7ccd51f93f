"""Reads the study's run JSONs and images and derives its numbers.

* RMSE: as the renderer computes it, sqrt(mean over pixels and channels of (img - ref)^2), in
  float64 (`rmse`); the figures and tables use the renderer's per-frame `rmse` from the JSONs.
* Wall-clock of a run after frame n: timings_ms.build (scene acceleration structure) +
  bvh_build_ms (light BVH and influence boxes) + tree_build_ms (the light tree of the tree and
  grid sources) + emitter_tracer_build_ms (the BSDF rays' BVH over the emitters; each 0 where
  a method has none) + the sum of the frame times `ms` of frames 1..n (the grid's cells are made
  during frames, so their time is in the frames').
* Relative bias of a variant: sum over the image of (img - ref) / sum(ref), img the
  accumulation of the preset's bias frames (a bias run, or the main run when the preset's bias
  frames equal its frames). The reference's own standard error of that ratio,
  sqrt(sum REF.var) / sum(ref), is reported beside it (REF.var.exr is the variance of the mean).
* Reference noise floor: sqrt(mean REF.var); an RMSE measured against the reference is
  sqrt(true RMSE^2 + floor^2) in expectation, so curves that reach it say nothing more.
* relMSE: mean over pixels and channels of (img - ref)^2 / (ref^2 + 0.01), the renderer's
  per-frame `relmse`.
* FLIP: the mean HDR-FLIP error (Andersson et al. 2021, the `flip-evaluator` package) of the
  first seed's first-frame and final images against the reference, ACES tone map, 67 pixels per
  degree; HDR-FLIP tone-maps both images at a range of exposures and keeps each pixel's worst.
  Each value is cached in the study's cache/flip folder (cached_flip_error), keyed by both
  files' contents.
* Seeds: a preset's runs are rendered with several independent seeds. Per-run figures are
  the seeds' means (`*_mean`) with their spread; the relative bias is the seeds' mean with a
  95% interval: half-width sqrt((t s / sqrt(n))^2 + (1.96 e_ref)^2), s the seeds' standard
  deviation (Student t with n - 1 degrees of freedom; with one seed the method's noise is not
  estimated and only the reference's error counts), e_ref the reference's own standard error.
  A variant is called biased only where the interval excludes zero.
* First frame over more seeds: frame 1's RMSE varies much from seed to seed (a firefly more or
  less), so each variant also renders frame 1 alone with the seeds after the main runs' (up to
  Preset.first_seeds in all). `first_frame` gives every variant's per-seed RMSE, their mean and
  a 95% interval of the mean, and the best unbiased configuration's mean over each other
  variant's (the issue's ratio) with a 95% interval: a percentile bootstrap over the seeds, each
  resample drawing seeds with replacement and keeping each seed's two RMSEs together (so a seed
  that is hard for both counts once), 4,000 resamples from a fixed seed (the same figures from
  the same runs); and each variant's median and worst seed, which show a heavy tail (rare
  large fireflies, whose share of the mean few seeds see) that the interval cannot.
* Equal time: the RMSE after a wall-clock budget is that of the last frame finished within it
  (build times included), the mean over the seeds; none where even the first frame takes
  longer. When frame n finishes comes from the variant's frame cost (FrameCost): the set-up,
  frame 1 and the later frames, each the median over all its seeds' runs, so that a burst of
  load on a shared machine during one run moves the verdict little. `equal_time_measured` is
  the same with each run's own clock (what the RMSE-against-time figure plots).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .exr import read_exr
from .presets import BEST_UNBIASED
from .runner import Run, SceneInstance, Study, load_json

__all__ = ["rmse", "relative_bias", "bias_interval", "bootstrap_mean_interval", "paired_ratio_interval",
           "first_frame", "first_frame_rows", "first_frame_scenes", "write_csvs", "flip_error", "cached_flip_error",
           "flip_cache_path", "FrameCost", "RunResult", "SceneResult", "collect", "mean_rmse_at",
           "rmse_at_equal_time", "STAGES"]

STAGES = ("primary", "candidates", "temporal", "spatial", "shading")


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return float(np.sqrt(np.mean(d * d)))


def relative_bias(img: np.ndarray, ref: np.ndarray) -> float:
    img = np.asarray(img, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    return float((img - ref).sum() / ref.sum())


# Student t quantiles t_{0.975, dof} for the bias interval.
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
         15: 2.131, 20: 2.086, 30: 2.042}


def _t975(dof: int) -> float:
    if dof in _T975:
        return _T975[dof]
    below = [d for d in _T975 if d < dof]
    return 1.96 if dof > 30 else _T975[max(below)]  # conservative between tabulated values


def bias_interval(biases: list[float], ref_err: float | None) -> dict:
    """Mean relative bias of the seeds and its 95% interval half-width (results' docstring)."""
    b = np.asarray(biases, dtype=np.float64)
    n = len(b)
    mean = float(b.mean())
    seed_term = _t975(n - 1) * float(b.std(ddof=1)) / np.sqrt(n) if n > 1 else 0.0
    ref_term = 1.96 * (ref_err or 0.0)
    half = float(np.hypot(seed_term, ref_term))
    return {"rel_bias": mean, "half_width": half, "seeds": n, "per_seed": [float(x) for x in b],
            "biased": bool(abs(mean) > half) if half > 0 else None}


def bootstrap_mean_interval(x: list[float], resamples: int = 4000, seed: int = 0) -> list[float] | None:
    """95% percentile bootstrap interval of the mean of x (None with fewer than 2 values)."""
    a = np.asarray(x, dtype=np.float64)
    if len(a) < 2:
        return None
    idx = np.random.default_rng(seed).integers(0, len(a), size=(resamples, len(a)))
    means = a[idx].mean(axis=1)
    return [float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))]


def paired_ratio_interval(a: list[float], b: list[float], resamples: int = 4000, seed: int = 0) -> dict:
    """mean(a) / mean(b) over paired values (a[i], b[i] of one seed) and its 95% percentile
    bootstrap interval, each resample drawing the pairs with replacement (None with fewer than
    2 pairs)."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(x) != len(y) or len(x) == 0:
        raise ValueError("paired_ratio_interval: a and b need the same, non-zero length")
    ratio = float(x.mean() / y.mean())
    if len(x) < 2:
        return {"ratio": ratio, "ci95": None, "pairs": len(x)}
    idx = np.random.default_rng(seed).integers(0, len(x), size=(resamples, len(x)))
    r = x[idx].mean(axis=1) / y[idx].mean(axis=1)
    return {"ratio": ratio, "ci95": [float(np.quantile(r, 0.025)), float(np.quantile(r, 0.975))], "pairs": len(x)}


FLIP_PARAMETERS = {"tonemapper": "ACES"}


def flip_error(img: np.ndarray, ref: np.ndarray) -> float | None:
    """Mean HDR-FLIP of img against ref (ACES tone map, 67 ppd); None without flip-evaluator."""
    try:
        import flip_evaluator
    except ImportError:
        return None
    a = np.ascontiguousarray(np.clip(np.nan_to_num(ref, nan=0.0, posinf=0.0), 0, None), dtype=np.float32)
    b = np.ascontiguousarray(np.clip(np.nan_to_num(img, nan=0.0, posinf=0.0), 0, None), dtype=np.float32)
    _, mean, _ = flip_evaluator.evaluate(a, b, "HDR", inputsRGB=False, applyMagma=False, computeMeanError=True,
                                         parameters=dict(FLIP_PARAMETERS))
    return float(mean)


def _file_digest(path: Path, memo: dict[Path, str]) -> str:
    if path not in memo:
        memo[path] = hashlib.sha256(path.read_bytes()).hexdigest()
    return memo[path]


def _flip_version() -> str | None:
    try:
        return importlib.metadata.version("flip-evaluator")
    except importlib.metadata.PackageNotFoundError:
        return None


def flip_cache_path(study_out: Path, img_path: Path) -> Path:
    """Where the study in study_out keeps the FLIP of its image img_path: the image's path under
    study_out mirrored under study_out/cache/flip, with .json appended (out of the run folders,
    whose JSON files are the runs')."""
    return study_out / "cache" / "flip" / (str(img_path.relative_to(study_out)) + ".json")


def cached_flip_error(img_path: Path, ref_path: Path, ref: np.ndarray, cache: Path,
                      memo: dict[Path, str] | None = None, img: np.ndarray | None = None) -> float | None:
    """flip_error of the image file img_path against ref (the image of ref_path), kept in the
    file cache: a later pass (a resume, --report-only) whose image and reference files are byte
    for byte the same (their SHA-256) and whose flip-evaluator version is the same reads the
    value instead of computing it again. The file is written whole (a temporary file renamed)
    or not at all; one that does not parse or does not match is recomputed. memo keeps each
    file's digest for the pass; img, when given, is img_path's image already read."""
    version = _flip_version()
    if version is None:
        return None
    memo = {} if memo is None else memo
    key = {"image_sha256": _file_digest(img_path, memo), "reference_sha256": _file_digest(ref_path, memo),
           "flip_evaluator": version, "parameters": FLIP_PARAMETERS}
    old = load_json(cache) if cache.is_file() else None
    if isinstance(old, dict) and isinstance(old.get("flip"), (int, float)) and \
            all(old.get(k) == v for k, v in key.items()):
        return float(old["flip"])
    value = flip_error(read_exr(img_path) if img is None else img, ref)
    cache.parent.mkdir(parents=True, exist_ok=True)
    tmp = cache.with_name(cache.name + ".tmp")
    tmp.write_text(json.dumps({**key, "flip": value}, indent=1) + "\n")
    tmp.replace(cache)
    return value


def setup_ms(j: dict) -> float:
    """A run JSON's set-up before its first frame (the module's wall-clock): the scene's
    acceleration structure and the estimator's light structures."""
    return (float(j.get("timings_ms", {}).get("build", 0.0)) +
            sum(float(j.get(k, 0.0)) for k in ("bvh_build_ms", "tree_build_ms", "emitter_tracer_build_ms")))


@dataclass
class RunResult:
    run: Run
    json: dict

    @property
    def label(self) -> str:
        return self.run.label

    @property
    def frames(self) -> list[dict]:
        return self.json.get("frames", [])

    def curve(self, metric: str) -> tuple[np.ndarray, np.ndarray]:
        """Frames and the per-frame values of a metric of the run JSON's frames (rmse, relmse)."""
        fr = [f for f in self.frames if metric in f]
        return np.array([f["frame"] for f in fr]), np.array([f[metric] for f in fr], dtype=float)

    @property
    def rmse_curve(self) -> tuple[np.ndarray, np.ndarray]:
        return self.curve("rmse")

    def rmse_at(self, frame: int) -> float | None:
        return self.metric_at("rmse", frame)

    def metric_at(self, metric: str, frame: int) -> float | None:
        for f in self.frames:
            if f["frame"] == frame:
                return f.get(metric)
        return None

    def rmse_within(self, seconds: float) -> float | None:
        """RMSE of the last frame finished within `seconds` of wall-clock (None: no frame yet)."""
        done = [i for i, w in enumerate(self.wall_s) if w <= seconds]
        return self.frames[done[-1]].get("rmse") if done else None

    @property
    def temporal_curve(self) -> tuple[np.ndarray, np.ndarray]:
        """Frames and their temporal_rmse (moving lights: per-frame references)."""
        fr = [f for f in self.frames if "temporal_rmse" in f]
        return np.array([f["frame"] for f in fr]), np.array([f["temporal_rmse"] for f in fr], dtype=float)

    @property
    def frame_ms(self) -> np.ndarray:
        return np.array([f["ms"] for f in self.frames], dtype=float)

    def stage_ms(self, stage: str) -> np.ndarray:
        return np.array([f.get("stages", {}).get(stage, 0.0) for f in self.frames], dtype=float)

    @property
    def setup_ms(self) -> float:
        return setup_ms(self.json)

    @property
    def wall_s(self) -> np.ndarray:
        return (self.setup_ms + np.cumsum(self.frame_ms)) / 1000.0


@dataclass(frozen=True)
class FrameCost:
    """A variant's time model, from all its seeds' runs: frame n finishes at setup + first +
    (n - 1) later ms after the start. `setup` and `first` are the medians over the runs of the
    set-up and frame 1 (which pays one-time costs: first touches of the buffers), `later` the
    median of every run's frames 2 to n."""
    setup: float
    first: float
    later: float

    @staticmethod
    def of(runs: list["RunResult"]) -> "FrameCost | None":
        timed = [r for r in runs if len(r.frame_ms)]
        if not timed:
            return None
        later = np.concatenate([r.frame_ms[1:] for r in timed])
        first = float(np.median([r.frame_ms[0] for r in timed]))
        return FrameCost(float(np.median([r.setup_ms for r in timed])), first,
                         float(np.median(later)) if len(later) else first)

    def wall_ms(self, n: int) -> float:
        """When frame n (1-based) finishes."""
        return self.setup + self.first + (n - 1) * self.later

    def frames_within(self, ms: float, frames: int) -> int:
        """How many of `frames` frames finish within `ms` (0: not even the first)."""
        if self.wall_ms(1) > ms:
            return 0
        return min(frames, 1 + int((ms - self.setup - self.first) // self.later) if self.later > 0 else frames)

    def as_dict(self) -> dict:
        return {"setup": self.setup, "first": self.first, "later": self.later}


def mean_rmse_at(runs: list["RunResult"], frame: int) -> float | None:
    """The seeds' mean RMSE at `frame` (None where a run has none there)."""
    xs = [r.rmse_at(frame) for r in runs]
    return float(np.mean(xs)) if xs and all(x is not None for x in xs) else None


def rmse_at_equal_time(runs: list["RunResult"], seconds: float, cost: FrameCost | None = None) -> float | None:
    """The seeds' mean RMSE at the last frame that finishes within `seconds` by the runs'
    FrameCost (`cost`, made from the runs where not given; None: not even the first)."""
    cost = cost or FrameCost.of(runs)
    if cost is None:
        return None
    n = cost.frames_within(1000.0 * seconds, min(len(r.frame_ms) for r in runs))
    return mean_rmse_at(runs, n) if n > 0 else None


@dataclass
class SceneResult:
    inst: SceneInstance
    ref_json: dict
    ref_path: Path
    main: list[RunResult] = field(default_factory=list)   # the first seed's runs
    seeded: dict = field(default_factory=dict)      # run label -> [RunResult of every seed], first seed first
    flip: dict = field(default_factory=dict)        # run label -> {"first": FLIP, "final": FLIP} (first seed)
    bias: dict = field(default_factory=dict)        # variant label -> dict(rel_bias, half_width, ref_err, ...)
    bvh: dict = field(default_factory=dict)         # "simple"/"visibility" -> RunResult
    first: dict = field(default_factory=dict)       # run label -> {seed: frame-1 RMSE}, main and first runs
    noise_floor: float = float("nan")

    @property
    def label(self) -> str:
        return self.inst.label


def collect(study: Study, compute_bias: bool = True, compute_flip: bool = True) -> list[SceneResult]:
    """Loads every planned run's JSON (runs must be complete)."""
    out: list[SceneResult] = []
    for inst in study.scenes:
        # The final image's reference (moving lights: the last frame's); frame 1's for the first.
        final_ref = inst.final_ref_path
        ref_json = load_json(final_ref.with_suffix(".json")) or {}
        sr = SceneResult(inst, ref_json, final_ref)
        ref = read_exr(final_ref)
        first_ref_path = inst.ref_of(1) if inst.frames > 1 else final_ref
        first_ref = read_exr(first_ref_path) if inst.frames > 1 else ref
        digests: dict[Path, str] = {}     # SHA-256 of the files the FLIP cache is keyed by
        var_path = final_ref.with_name(final_ref.stem + ".var.exr")
        var = read_exr(var_path) if var_path.is_file() else None
        if var is not None:
            sr.noise_floor = float(np.sqrt(np.mean(var.astype(np.float64))))
        jsons: dict[Path, dict] = {}      # each run's JSON, read once
        biases: dict[Path, float] = {}    # relative bias of the final images already read
        for r in study.runs:
            if r.scene is not inst:
                continue
            j = jsons[r.json_path] = load_json(r.json_path)
            if j is None:
                hint = ("; --first-seeds 0 makes a report without the first-frame runs" if r.kind == "first" else "")
                raise FileNotFoundError(f"missing run output {r.json_path} (run restir-study without --report-only "
                                        f"to render it{hint})")
            rr = RunResult(r, j)
            if r.kind in ("main", "first"):
                sr.first.setdefault(r.label, {})[r.seed] = rr.rmse_at(1)
            if r.kind == "main":
                sr.seeded.setdefault(r.label, []).append(rr)
                if r.seed == study.preset.seed:
                    sr.main.append(rr)
                    if compute_flip:
                        first, final = r.frame_path(1), read_exr(r.out)
                        biases[r.out] = relative_bias(final, ref)
                        sr.flip[r.label] = {
                            "first": (cached_flip_error(first, first_ref_path, first_ref,
                                                        flip_cache_path(study.out, first), digests)
                                      if first.is_file() else None),
                            "final": cached_flip_error(r.out, final_ref, ref, flip_cache_path(study.out, r.out),
                                                       digests, img=final)}
            elif r.kind == "bvh":
                sr.bvh[r.sets.get("bvh.boxes", "simple")] = rr
        if compute_bias:
            ref_sum = float(ref.astype(np.float64).sum())
            ref_err = float(np.sqrt(var.astype(np.float64).sum()) / ref_sum) if var is not None else None
            for v in study.variants:
                brs = study.bias_runs(inst, v)
                if not brs:
                    continue
                rel = [biases[br.out] if br.out in biases else relative_bias(read_exr(br.out), ref) for br in brs]
                b = bias_interval(rel, ref_err)
                b.update({"ref_err": ref_err, "frames": brs[0].frames, "runs": [str(br.json_path) for br in brs],
                          "nan_count": sum(jsons[br.json_path].get("nan_count") or 0 for br in brs)})
                sr.bias[v.label] = b
        out.append(sr)
    return out


def first_frame(sr: SceneResult) -> dict:
    """The first-frame comparison (module docstring): per variant its seeds' frame-1 RMSE, mean
    and 95% interval, median and worst seed (max, max_seed); the best unbiased configuration's
    ratio to every other variant."""
    runs = {}
    for label, by_seed in sr.first.items():
        seeds = sorted(s for s, v in by_seed.items() if v is not None)
        rm = [by_seed[s] for s in seeds]
        runs[label] = {"seeds": seeds, "rmse": rm, "mean": float(np.mean(rm)) if rm else None,
                       "ci95": bootstrap_mean_interval(rm), "median": float(np.median(rm)) if rm else None,
                       "max": float(np.max(rm)) if rm else None, "max_seed": seeds[int(np.argmax(rm))] if rm else None}
    out = {"runs": runs, "best_unbiased": BEST_UNBIASED if BEST_UNBIASED in runs else None, "best_unbiased_vs": {}}
    if out["best_unbiased"]:
        best = sr.first[BEST_UNBIASED]
        for label, by_seed in sr.first.items():
            seeds = sorted(s for s in by_seed if by_seed[s] is not None and best.get(s) is not None)
            if label != BEST_UNBIASED and seeds:
                out["best_unbiased_vs"][label] = paired_ratio_interval([best[s] for s in seeds],
                                                                       [by_seed[s] for s in seeds])
    return out


def first_frame_scenes(summ: dict) -> list[dict]:
    """The scene summaries whose first-frame comparison the report and scripts/study_table.py
    show: those with first-frame runs, and none unless there are more first-frame seeds than
    main ones (else the main tables already hold every figure)."""
    if len(summ.get("first_seeds", [])) <= len(summ.get("seeds", [])):
        return []
    return [s for s in summ["scenes"] if (s.get("first_frame") or {}).get("runs")]


def first_frame_rows(scene: dict) -> list[tuple[str, str, str, str, str]]:
    """A scene summary's first-frame comparison as text cells, one row per variant (the runs'
    order): the label, "mean [lo, hi]" of its frame-1 RMSE, its median, its worst seed's RMSE
    ("max (seed N)"), and "ratio [lo, hi]" of the best unbiased configuration's mean over it
    ("-" for itself or without it)."""
    ff = scene.get("first_frame") or {}
    rows = []

    def cell(x, ci, spec):
        return "-" if x is None else format(x, spec) + (f" [{ci[0]:{spec}}, {ci[1]:{spec}}]" if ci else "")

    for r in scene["runs"]:
        f = ff.get("runs", {}).get(r["label"])
        if f is None or r.get("sweep"):
            continue
        vs = ff.get("best_unbiased_vs", {}).get(r["label"])
        worst = "-" if f.get("max") is None else f"{f['max']:.4f} (seed {f['max_seed']})"
        rows.append((r["label"], cell(f["mean"], f["ci95"], ".4f"), cell(f.get("median"), None, ".4f"), worst,
                     cell(vs["ratio"], vs["ci95"], ".3f") if vs else "-"))
    return rows


def fmt_budget(seconds: float) -> str:
    return f"{seconds:g} s"


def summary(study: Study, scenes: list[SceneResult]) -> dict:
    """Every derived number of the study, for summary.json and the report."""
    p = study.preset
    res = {"preset": p.name, "dynamic": p.dynamic, "width": p.width, "height": p.height, "frames": p.frames,
           "bias_frames": p.bias_frames,
           "seeds": study.seeds(), "first_seeds": study.seeds() + study.first_seeds(), "budgets_s": list(p.budgets_s),
           "binary": str(study.binary), "scenes": []}
    for sr in scenes:
        s = {"scene": sr.label, "hash": sr.ref_json.get("scene", {}).get("hash"), "reference": {
            "path": str(sr.ref_path), "spp": sr.ref_json.get("spp"), "rel_err": sr.ref_json.get("rel_err"),
            "render_ms": sr.ref_json.get("timings_ms", {}).get("render"), "noise_floor": sr.noise_floor},
            "runs": [], "bias": sr.bias, "bvh": {}, "first_frame": first_frame(sr)}
        for rr in sr.main:
            j = rr.json
            seeds = sr.seeded.get(rr.label, [rr])
            mean = lambda xs: float(np.mean(xs)) if xs and all(x is not None for x in xs) else None  # noqa: E731
            cost = FrameCost.of(seeds)
            s["runs"].append({
                "label": rr.label, "method": rr.run.variant.method, "sweep": rr.run.sweep,
                "json": str(rr.run.json_path), "seeds": [x.run.seed for x in seeds],
                "rmse_first": rr.rmse_at(1), "rmse_final": j.get("rmse"),
                "rmse_first_mean": mean([x.rmse_at(1) for x in seeds]),
                "rmse_final_mean": mean([x.json.get("rmse") for x in seeds]),
                "rmse_final_per_seed": [x.json.get("rmse") for x in seeds],
                "relmse_first_mean": mean([x.metric_at("relmse", 1) for x in seeds]),
                "relmse_final_mean": mean([x.json.get("relmse") for x in seeds]),
                "flip_first": sr.flip.get(rr.label, {}).get("first"),
                "flip_final": sr.flip.get(rr.label, {}).get("final"),
                "equal_time": {fmt_budget(t): rmse_at_equal_time(seeds, t, cost) for t in p.budgets_s},
                "equal_time_measured": {fmt_budget(t): mean([x.rmse_within(t) for x in seeds]) for t in p.budgets_s},
                "frame_cost_ms": cost.as_dict() if cost else None,
                "rmse_curve_mean": [mean_rmse_at(seeds, n) for n in range(1, len(rr.frame_ms) + 1)],
                "median_frame_ms": float(np.median(rr.frame_ms)) if len(rr.frame_ms) else None,
                "median_update_ms": float(np.median(rr.stage_ms("update"))) if len(rr.frame_ms) else None,
                "light_update_ms": j.get("light_update_ms"),
                "rmse_per_frame_mean": mean([float(np.mean(x.rmse_curve[1])) if len(x.rmse_curve[1]) else None
                                             for x in seeds]),
                "temporal_rmse_mean": mean([x.json.get("temporal_rmse") for x in seeds]),
                "min_frame_ms": float(rr.frame_ms.min()) if len(rr.frame_ms) else None,
                "max_frame_ms": float(rr.frame_ms.max()) if len(rr.frame_ms) else None,
                "build_ms": j.get("timings_ms", {}).get("build"), "bvh_build_ms": j.get("bvh_build_ms"),
                "relevant_mean": j.get("relevant_mean"), "relevant_max": j.get("relevant_max"),
                "relevant_empty_fraction": j.get("relevant_empty_fraction"), "nan_count": j.get("nan_count"),
            })
        for boxes, rr in sr.bvh.items():
            s["bvh"][boxes] = {"bvh_build_ms": rr.json.get("bvh_build_ms"), "bvh_boxes_ms": rr.json.get("bvh_boxes_ms"),
                               "relevant_mean": rr.json.get("relevant_mean"), "rmse_first": rr.json.get("rmse"),
                               "json": str(rr.run.json_path)}
        res["scenes"].append(s)
    return res


def write_csvs(out: Path, scenes: list[SceneResult], summ: dict) -> list[Path]:
    """The study's numbers as CSV files in `out`, for spreadsheets and data-frame tools (each
    written through a temporary name):

    * curves.csv: one row per main run and frame (every seed): scene, method, seed, frame, rmse,
      relmse, frame_ms, wall_s (set-up included, as results' docstring defines it).
    * first_frame.csv: one row per method and seed of the first-frame comparison: scene,
      method, seed, rmse.
    * methods.csv: one row per scene and method: the seeds' means at frame 1 and the last
      frame, the median frame ms, the RMSE at each equal-time budget, the relative bias with
      its 95% half-width, the first-frame mean with its interval, median and worst seed's RMSE,
      and the best unbiased configuration's ratio to it with its interval (empty where none).
    """
    import csv

    def write(name: str, header: list[str], rows) -> Path:
        path = out / name
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows([("" if v is None else v) for v in row] for row in rows)
        tmp.replace(path)
        return path

    def curve_rows():
        for sr in scenes:
            for label, runs in sr.seeded.items():
                for rr in runs:
                    wall = rr.wall_s
                    for i, f in enumerate(rr.frames):
                        yield (sr.label, label, rr.run.seed, f["frame"], f.get("rmse"), f.get("relmse"), f.get("ms"),
                               float(wall[i]))

    def first_rows():
        for s in summ["scenes"]:
            for label, f in (s.get("first_frame") or {}).get("runs", {}).items():
                for seed, e in zip(f["seeds"], f["rmse"]):
                    yield (s["scene"], label, seed, e)

    budgets = [fmt_budget(t) for t in summ.get("budgets_s", [])]

    def method_rows():
        for s in summ["scenes"]:
            ff = s.get("first_frame") or {}
            for r in s["runs"]:
                b = s["bias"].get(r["label"]) or {}
                f = ff.get("runs", {}).get(r["label"]) or {}
                vs = ff.get("best_unbiased_vs", {}).get(r["label"]) or {}
                ci, vci = f.get("ci95") or (None, None), vs.get("ci95") or (None, None)
                yield (s["scene"], r["label"], r["rmse_first_mean"], r["rmse_final_mean"], r["median_frame_ms"],
                       *[r["equal_time"].get(t) for t in budgets], b.get("rel_bias"), b.get("half_width"),
                       f.get("mean"), ci[0], ci[1], f.get("median"), f.get("max"), vs.get("ratio"), vci[0], vci[1])

    return [write("curves.csv", ["scene", "method", "seed", "frame", "rmse", "relmse", "frame_ms", "wall_s"],
                  curve_rows()),
            write("first_frame.csv", ["scene", "method", "seed", "rmse"], first_rows()),
            write("methods.csv", ["scene", "method", "rmse_first_mean", "rmse_final_mean", "median_frame_ms",
                                  *[f"rmse_equal_time_{t.replace(' ', '')}" for t in budgets], "rel_bias",
                                  "rel_bias_half_width", "first_frame_mean", "first_frame_lo", "first_frame_hi",
                                  "first_frame_median", "first_frame_max",
                                  "best_unbiased_ratio", "best_unbiased_ratio_lo", "best_unbiased_ratio_hi"],
                  method_rows())]
