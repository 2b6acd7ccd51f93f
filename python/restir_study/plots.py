"""The study's figures (matplotlib, Agg backend), each written as PNG and SVG into <out>/figures/.

Per scene: rmse_frames_<scene> (RMSE of the accumulated image against frame, log y, one line per
method: the seeds' mean, with their min..max as a band; the reference's noise floor dashed), frame_time_<scene> (median time of each stage per
frame, stacked, with min..max whiskers of the whole frame time over the run's frames),
crops_<scene> (first-frame crops of every method beside the reference, and per-pixel error maps
|img - ref| / mean(ref), mean over channels), rmse_time_<scene> (RMSE against wall-clock seconds).
Over scenes: bvh_build (light BVH build time, simple against visibility influence boxes).
With a method sweep: sweep_<key> (RMSE at frame 1 and at the last frame against the value).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from PIL import Image  # noqa: E402

from .exr import read_exr  # noqa: E402
from .presets import slugify  # noqa: E402
from .results import STAGES, SceneResult  # noqa: E402

__all__ = ["make_figures", "crop_box", "crop_png"]

STAGE_COLORS = {"primary": "#4c72b0", "candidates": "#dd8452", "temporal": "#55a868", "spatial": "#c44e52",
                "shading": "#8172b3"}


def _save(fig, figdir: Path, name: str) -> dict:
    figdir.mkdir(parents=True, exist_ok=True)
    png, svg = figdir / f"{name}.png", figdir / f"{name}.svg"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    fig.savefig(svg, bbox_inches="tight")
    plt.close(fig)
    return {"name": name, "png": png, "svg": svg}


def crop_box(width: int, height: int, crop: tuple[int, int]) -> tuple[int, int, int, int]:
    """Centred crop (x0, y0, x1, y1) of at most `crop` pixels."""
    cw, ch = min(crop[0], width), min(crop[1], height)
    x0, y0 = (width - cw) // 2, (height - ch) // 2
    return x0, y0, x0 + cw, y0 + ch


def crop_png(path: Path, box) -> Image.Image:
    with Image.open(path) as im:
        return im.convert("RGB").crop(box)


def _colors(labels):
    n = 10 if len(labels) <= 10 else 20  # distinct colours for up to 20 methods
    cmap = plt.get_cmap("tab10" if n == 10 else "tab20")
    return {lab: cmap(i % n) for i, lab in enumerate(labels)}


def seed_curves(sr: SceneResult, rr, metric: str = "rmse") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                                     np.ndarray]:
    """Frames, the seeds' mean of a metric (rmse, relmse), their min and max, and the mean
    wall-clock seconds per frame."""
    runs = sr.seeded.get(rr.label, [rr])
    f, _ = rr.curve(metric)
    same = [r for r in runs if len(r.curve(metric)[1]) == len(f)]
    curves = np.array([r.curve(metric)[1] for r in same])
    walls = np.array([r.wall_s[[int(x) - 1 for x in f]] for r in same])
    return f, curves.mean(axis=0), curves.min(axis=0), curves.max(axis=0), walls.mean(axis=0)


def _finish_curves(ax, xlabel: str, ylabel: str, title: str) -> None:
    """The curve figures' common axes: log error axis, labels, grid, legend."""
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)


def fig_temporal(sr: SceneResult, figdir: Path) -> dict:
    """Moving lights: each frame's temporal_rmse, the seeds' mean with a min..max band."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = _colors([r.label for r in sr.main])
    for rr in sr.main:
        f, _ = rr.temporal_curve
        runs = [r for r in sr.seeded.get(rr.label, [rr]) if len(r.temporal_curve[1]) == len(f)]
        if not len(f) or not runs:
            continue
        c = np.array([r.temporal_curve[1] for r in runs])
        ax.plot(f, c.mean(axis=0), marker="o", ms=3, label=rr.label, color=colors[rr.label])
        if len(runs) > 1:
            ax.fill_between(f, c.min(axis=0), c.max(axis=0), color=colors[rr.label], alpha=0.18, lw=0)
    _finish_curves(ax, "frame", "temporal RMSE: (frame - last) - (ref - last ref)", f"{sr.label}: temporal stability")
    return _save(fig, figdir, f"temporal_{slugify(sr.label)}")


def fig_rmse_frames(sr: SceneResult, figdir: Path, metric: str = "rmse") -> dict:
    """RMSE (or relMSE) against the frame, the seeds' mean with their min..max band."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = _colors([r.label for r in sr.main])
    seeds = 1
    name = "relMSE" if metric == "relmse" else "RMSE"
    for rr in sr.main:
        f, e, lo, hi, _ = seed_curves(sr, rr, metric)
        seeds = max(seeds, len(sr.seeded.get(rr.label, [rr])))
        ax.plot(f, e, marker="o", ms=3, label=rr.label, color=colors[rr.label])
        if np.any(hi > lo):
            ax.fill_between(f, lo, hi, color=colors[rr.label], alpha=0.18, lw=0)
    if metric == "rmse" and np.isfinite(sr.noise_floor) and sr.noise_floor > 0:
        ax.axhline(sr.noise_floor, ls="--", color="gray", lw=1, label="reference noise floor")
    moving = sr.inst.frames > 1
    _finish_curves(ax, "frame", (f"{name} of the frame's own image" if moving else f"{name} of the accumulated image") +
                   (f" (mean of {seeds} seeds, band min..max)" if seeds > 1 else ""), f"{sr.label}: {name} vs frame")
    return _save(fig, figdir, f"{metric}_frames_{slugify(sr.label)}")


def fig_flip(sr: SceneResult, figdir: Path) -> dict:
    """Mean HDR-FLIP of the first and the last frame per method (the first seed's images)."""
    labels = [r.label for r in sr.main]
    fig, ax = plt.subplots(figsize=(max(6.4, 0.9 * len(labels) + 2), 4.2))
    x = np.arange(len(labels))
    for k, (which, shade) in enumerate((("first", 0.45), ("final", 0.85))):
        vals = [sr.flip.get(lab, {}).get(which) for lab in labels]
        ax.bar(x + (k - 0.5) * 0.38, [v if v is not None else 0 for v in vals], width=0.38, color=str(1 - shade),
               label="frame 1" if which == "first" else "last frame")
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("mean HDR-FLIP (ACES tone map)")
    ax.set_title(f"{sr.label}: FLIP, first and last frame")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, figdir, f"flip_{slugify(sr.label)}")


def fig_rmse_time(sr: SceneResult, figdir: Path) -> dict:
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = _colors([r.label for r in sr.main])
    for rr in sr.main:
        f, e, lo, hi, w = seed_curves(sr, rr)
        ax.plot(w, e, marker="o", ms=3, label=rr.label, color=colors[rr.label])
        if np.any(hi > lo):
            ax.fill_between(w, lo, hi, color=colors[rr.label], alpha=0.18, lw=0)
    if np.isfinite(sr.noise_floor) and sr.noise_floor > 0:
        ax.axhline(sr.noise_floor, ls="--", color="gray", lw=1, label="reference noise floor")
    ax.set_xscale("log")
    _finish_curves(ax, "wall-clock seconds (build + light BVH build + frames)", "RMSE", f"{sr.label}: RMSE vs time")
    return _save(fig, figdir, f"rmse_time_{slugify(sr.label)}")


def fig_frame_time(sr: SceneResult, figdir: Path) -> dict:
    labels = [r.label for r in sr.main]
    fig, ax = plt.subplots(figsize=(max(6.4, 0.9 * len(labels) + 2), 4.2))
    x = np.arange(len(labels))
    bottom = np.zeros(len(labels))
    for st in STAGES:
        med = np.array([np.median(r.stage_ms(st)) if r.frames else 0.0 for r in sr.main])
        ax.bar(x, med, bottom=bottom, color=STAGE_COLORS[st], label=st, width=0.65)
        bottom += med
    tot_med = np.array([np.median(r.frame_ms) for r in sr.main])
    lo = np.array([r.frame_ms.min() for r in sr.main])
    hi = np.array([r.frame_ms.max() for r in sr.main])
    ax.errorbar(x, tot_med, yerr=[tot_med - lo, hi - tot_med], fmt="k_", ms=14, capsize=4, lw=1,
                label="frame total: median, min..max")
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("ms per frame")
    n = len(sr.main[0].frames) if sr.main else 0
    ax.set_title(f"{sr.label}: frame time by stage (medians over {n} frames)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, figdir, f"frame_time_{slugify(sr.label)}")


def fig_bvh_build(scenes: list[SceneResult], figdir: Path) -> dict | None:
    scenes = [s for s in scenes if s.bvh]
    if not scenes:
        return None
    fig, ax = plt.subplots(figsize=(max(6.4, 1.2 * len(scenes) + 2), 4.2))
    x = np.arange(len(scenes))
    w = 0.38
    for i, (boxes, color) in enumerate((("simple", "#4c72b0"), ("visibility", "#dd8452"))):
        vals = [s.bvh[boxes].json.get("bvh_build_ms", 0.0) if boxes in s.bvh else 0.0 for s in scenes]
        boxes_ms = [s.bvh[boxes].json.get("bvh_boxes_ms", 0.0) if boxes in s.bvh else 0.0 for s in scenes]
        ax.bar(x + (i - 0.5) * w, vals, w, color=color, label=f"{boxes} boxes (total)")
        ax.bar(x + (i - 0.5) * w, boxes_ms, w, color="none", edgecolor="k", hatch="//", lw=0.5,
               label="of which influence boxes" if i == 0 else None)
    ax.set_xticks(x, [s.label for s in scenes])
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylabel("light BVH build ms (bvh_build_ms)")
    ax.set_title("light BVH build time: simple vs visibility influence boxes")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, figdir, "bvh_build")


def error_map(img: np.ndarray, ref: np.ndarray) -> np.ndarray:
    scale = max(float(np.mean(ref)), 1e-12)
    return np.mean(np.abs(img.astype(np.float64) - ref), axis=2) / scale


def fig_crops(sr: SceneResult, figdir: Path, crop: tuple[int, int]) -> dict:
    ref_path = sr.inst.ref_of(1)  # the first frame's (moving lights: one reference per frame)
    ref = read_exr(ref_path)
    h, w = ref.shape[:2]
    box = crop_box(w, h, crop)
    x0, y0, x1, y1 = box
    n = len(sr.main) + 1
    aspect = (y1 - y0) / max(1, x1 - x0)
    fig, axes = plt.subplots(2, n, figsize=(2.2 * n, 2.2 * 2 * aspect + 1.0), squeeze=False)
    ref_png = ref_path.with_suffix(".png")
    axes[0][0].imshow(crop_png(ref_png, box) if ref_png.is_file() else np.clip(ref[y0:y1, x0:x1], 0, 1))
    axes[0][0].set_title("reference", fontsize=8)
    axes[1][0].axis("off")
    maps = []
    for rr in sr.main:
        img = read_exr(rr.run.frame_path(1))
        maps.append(error_map(img[y0:y1, x0:x1], ref[y0:y1, x0:x1]))
    pos = np.concatenate([m[m > 0].ravel() for m in maps]) if maps else np.array([1.0])
    vmin, vmax = (np.percentile(pos, 2), np.percentile(pos, 99.5)) if pos.size else (1e-3, 1.0)
    vmax = max(vmax, vmin * 10)
    norm = LogNorm(vmin=max(vmin, 1e-6), vmax=vmax)
    im = None
    for i, (rr, m) in enumerate(zip(sr.main, maps), start=1):
        png = rr.run.frame_path(1, ".png")
        axes[0][i].imshow(crop_png(png, box))
        axes[0][i].set_title(f"{rr.label}\nframe 1, RMSE {rr.rmse_at(1):.3g}", fontsize=7)
        im = axes[1][i].imshow(np.maximum(m, norm.vmin), cmap="magma", norm=norm)
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    if im is not None:
        fig.colorbar(im, ax=axes[1, 1:].tolist(), shrink=0.8, label="|img - ref| / mean(ref)")
    fig.suptitle(f"{sr.label}: first frame, crop x {x0}..{x1}, y {y0}..{y1}", fontsize=9)
    return _save(fig, figdir, f"crops_{slugify(sr.label)}")


def _is_number(v) -> bool:
    try:
        float(v)
        return True
    except (TypeError, ValueError):
        return False


def fig_sweeps(scenes: list[SceneResult], figdir: Path, last_frame: int) -> list[dict]:
    keys = []
    for s in scenes:
        for rr in s.main:
            for k in rr.run.sweep:
                if k not in keys:
                    keys.append(k)
    figs = []
    for key in keys:
        # Numeric values on a (log) axis; named ones (e.g. candidates.bsdf_rays) side by side in
        # the order they were given.
        values = [rr.run.sweep[key] for s in scenes for rr in s.main if key in rr.run.sweep]
        names = list(dict.fromkeys(str(v) for v in values))
        numeric = all(_is_number(v) for v in values)
        fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 3.8), squeeze=False)
        for ax, s in zip(axes[0], scenes):
            groups: dict[str, list] = {}
            for rr in s.main:
                if key not in rr.run.sweep:
                    continue
                others = {k: v for k, v in rr.run.sweep.items() if k != key}
                g = rr.run.variant.label + "".join(f" {k}={v}" for k, v in others.items())
                v = rr.run.sweep[key]
                x = float(v) if numeric else float(names.index(str(v)))
                groups.setdefault(g, []).append((x, rr.rmse_at(1), rr.rmse_at(last_frame)))
            for g, pts in groups.items():
                pts.sort()
                xs = [p[0] for p in pts]
                line, = ax.plot(xs, [p[1] for p in pts], marker="o", ls="--", label=f"{g}, frame 1")
                ax.plot(xs, [p[2] for p in pts], marker="s", color=line.get_color(), label=f"{g}, frame {last_frame}")
            if not numeric:
                ax.set_xticks(range(len(names)), names)
            elif all(x > 0 for pts in groups.values() for x, _, _ in pts):
                ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(key)
            ax.set_ylabel("RMSE")
            ax.set_title(s.label)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=6)
        fig.suptitle(f"sweep of {key}: RMSE at frames 1 and {last_frame}")
        figs.append(_save(fig, figdir, f"sweep_{slugify(key)}"))
    return figs


# What make_figures' worker processes draw from: (scenes, figdir, crop). They are forked, so
# they inherit it instead of receiving the scenes' results pickled.
_FIGURE_JOB: tuple | None = None


def _scene_figures(i: int) -> list[dict]:
    """Scene i's figures of the current make_figures call."""
    scenes, figdir, crop = _FIGURE_JOB
    sr = scenes[i]
    figs = [fig_rmse_frames(sr, figdir), fig_frame_time(sr, figdir), fig_crops(sr, figdir, crop),
            fig_rmse_time(sr, figdir), fig_rmse_frames(sr, figdir, "relmse")]
    if sr.flip:
        figs.append(fig_flip(sr, figdir))
    if sr.inst.frames > 1:  # moving lights
        figs.insert(1, fig_temporal(sr, figdir))
    return figs


def make_figures(scenes: list[SceneResult], out: Path, crop: tuple[int, int], last_frame: int,
                 progress: bool = True) -> dict:
    """All figures; returns {"scenes": {label: [fig, ...]}, "global": [fig, ...]}. The scenes'
    figures are drawn in as many processes at once as there are cores and scenes (forked, where
    the platform has fork and the process has not loaded Ray; else one after another): the same
    files either way."""
    import concurrent.futures
    import contextlib
    import multiprocessing
    import os
    import sys

    from tqdm import tqdm

    global _FIGURE_JOB
    figdir = Path(out) / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    workers = min(len(scenes), os.cpu_count() or 1)
    bar = tqdm(total=len(scenes), desc="figures", unit="scene", disable=not progress)
    _FIGURE_JOB = (scenes, figdir, crop)
    # A forked child inherits the parent's memory but not its threads: where the process holds a
    # Ray client (`--ray`), the child freeing its copy of the client's gRPC channel can crash it
    # (a SIGSEGV in grpc_channel_destroy, seen in test_ray_study_gives_the_local_summary).
    parallel = workers > 1 and "fork" in multiprocessing.get_all_start_methods() and "ray" not in sys.modules
    try:
        with (concurrent.futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"))
              if parallel else contextlib.nullcontext()) as pool:
            per_scene = []
            for figs in (pool.map if parallel else map)(_scene_figures, range(len(scenes))):
                per_scene.append(figs)
                bar.update()
    finally:
        _FIGURE_JOB = None
        bar.close()
    res = {"scenes": {sr.label: figs for sr, figs in zip(scenes, per_scene)}, "global": []}
    b = fig_bvh_build(scenes, figdir)
    if b:
        res["global"].append(b)
    res["global"] += fig_sweeps(scenes, figdir, last_frame)
    return res
