"""Reads the study's run JSONs and images and derives its numbers.

* RMSE: as the renderer computes it, sqrt(mean over pixels and channels of (img - ref)^2), in
  float64 (`rmse`); the figures and tables use the renderer's per-frame `rmse` from the JSONs.
* Wall-clock of a run after frame n: timings_ms.build (scene acceleration structure) +
  bvh_build_ms (light BVH and influence boxes) + tree_build_ms (the light tree of the tree and
  grid sources; each 0 where a method has none) + the sum of the frame times `ms` of frames
  1..n (the grid's cells are made during frames, so their time is in the frames').
* Relative bias of a variant: sum over the image of (img - ref) / sum(ref), img the
  accumulation of the preset's bias frames (a bias run, or the main run when the preset's bias
  frames equal its frames). The reference's own standard error of that ratio,
  sqrt(sum REF.var) / sum(ref), is reported beside it (REF.var.exr is the variance of the mean).
* Reference noise floor: sqrt(mean REF.var); an RMSE measured against the reference is
  sqrt(true RMSE^2 + floor^2) in expectation, so curves that reach it say nothing more.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .exr import read_exr
from .runner import Run, SceneInstance, Study, load_json

__all__ = ["rmse", "relative_bias", "RunResult", "SceneResult", "collect", "STAGES"]

STAGES = ("primary", "candidates", "temporal", "spatial", "shading")


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return float(np.sqrt(np.mean(d * d)))


def relative_bias(img: np.ndarray, ref: np.ndarray) -> float:
    img = np.asarray(img, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    return float((img - ref).sum() / ref.sum())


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

    @property
    def rmse_curve(self) -> tuple[np.ndarray, np.ndarray]:
        fr = [f for f in self.frames if "rmse" in f]
        return np.array([f["frame"] for f in fr]), np.array([f["rmse"] for f in fr], dtype=float)

    def rmse_at(self, frame: int) -> float | None:
        for f in self.frames:
            if f["frame"] == frame:
                return f.get("rmse")
        return None

    @property
    def frame_ms(self) -> np.ndarray:
        return np.array([f["ms"] for f in self.frames], dtype=float)

    def stage_ms(self, stage: str) -> np.ndarray:
        return np.array([f.get("stages", {}).get(stage, 0.0) for f in self.frames], dtype=float)

    @property
    def setup_ms(self) -> float:
        j = self.json
        return (float(j.get("timings_ms", {}).get("build", 0.0)) + float(j.get("bvh_build_ms", 0.0)) +
                float(j.get("tree_build_ms", 0.0)))

    @property
    def wall_s(self) -> np.ndarray:
        return (self.setup_ms + np.cumsum(self.frame_ms)) / 1000.0


@dataclass
class SceneResult:
    inst: SceneInstance
    ref_json: dict
    ref_path: Path
    main: list[RunResult] = field(default_factory=list)
    bias: dict = field(default_factory=dict)        # variant label -> dict(rel_bias, ref_err, frames, run)
    bvh: dict = field(default_factory=dict)         # "simple"/"visibility" -> RunResult
    noise_floor: float = float("nan")

    @property
    def label(self) -> str:
        return self.inst.label


def collect(study: Study, compute_bias: bool = True) -> list[SceneResult]:
    """Loads every planned run's JSON (runs must be complete)."""
    out: list[SceneResult] = []
    for inst in study.scenes:
        ref_json = load_json(inst.ref_path.with_suffix(".json")) or {}
        sr = SceneResult(inst, ref_json, inst.ref_path)
        ref = read_exr(inst.ref_path)
        var_path = inst.ref_path.with_name(inst.ref_path.stem + ".var.exr")
        var = read_exr(var_path) if var_path.is_file() else None
        if var is not None:
            sr.noise_floor = float(np.sqrt(np.mean(var.astype(np.float64))))
        for r in study.runs:
            if r.scene is not inst:
                continue
            j = load_json(r.json_path)
            if j is None:
                raise FileNotFoundError(f"missing run output {r.json_path}")
            rr = RunResult(r, j)
            if r.kind == "main":
                sr.main.append(rr)
            elif r.kind == "bvh":
                sr.bvh[r.sets.get("bvh.boxes", "simple")] = rr
        if compute_bias:
            ref_sum = float(ref.astype(np.float64).sum())
            for v in study.variants:
                br = study.bias_run(inst, v)
                if br is None:
                    continue
                img = read_exr(br.out)
                sr.bias[v.label] = {
                    "rel_bias": relative_bias(img, ref),
                    "ref_err": float(np.sqrt(var.astype(np.float64).sum()) / ref_sum) if var is not None else None,
                    "frames": br.frames,
                    "run": str(br.json_path),
                    "nan_count": (load_json(br.json_path) or {}).get("nan_count"),
                }
        out.append(sr)
    return out


def summary(study: Study, scenes: list[SceneResult]) -> dict:
    """Every derived number of the study, for summary.json and the report."""
    p = study.preset
    res = {"preset": p.name, "width": p.width, "height": p.height, "frames": p.frames, "bias_frames": p.bias_frames,
           "binary": str(study.binary), "scenes": []}
    for sr in scenes:
        s = {"scene": sr.label, "hash": sr.ref_json.get("scene", {}).get("hash"), "reference": {
            "path": str(sr.ref_path), "spp": sr.ref_json.get("spp"), "rel_err": sr.ref_json.get("rel_err"),
            "render_ms": sr.ref_json.get("timings_ms", {}).get("render"), "noise_floor": sr.noise_floor},
            "runs": [], "bias": sr.bias, "bvh": {}}
        for rr in sr.main:
            j = rr.json
            s["runs"].append({
                "label": rr.label, "method": rr.run.variant.method, "sweep": rr.run.sweep,
                "json": str(rr.run.json_path), "rmse_first": rr.rmse_at(1), "rmse_final": j.get("rmse"),
                "median_frame_ms": float(np.median(rr.frame_ms)) if len(rr.frame_ms) else None,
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
