"""End-to-end tests of `restir-study` at the tiny preset (64x36, 3 frames) on two scenes."""

from __future__ import annotations

import csv
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import SEEDS, TINY_SCENES, read_stats, restir_bin, study_args
from restir_study import cli, read_exr
from restir_study.presets import BEST_UNBIASED, VARIANTS, get_preset, slugify
from restir_study.exr import write_exr
from restir_study.results import (FrameCost, RunResult, bias_interval, bootstrap_mean_interval, cached_flip_error,
                                  flip_error, paired_ratio_interval, relative_bias, rmse, rmse_at_equal_time)
from restir_study.runner import SceneInstance, Study

FIGS_PER_SCENE = ("rmse_frames", "frame_time", "crops", "rmse_time", "relmse_frames", "flip")


def main_jsons(out: Path):
    return sorted((out / "runs").glob("*/main/*.json"))


def test_end_to_end_outputs(tiny_study: Path):
    out = tiny_study
    figdir = out / "figures"
    for scene in TINY_SCENES:
        for kind in FIGS_PER_SCENE:
            for ext in ("png", "svg"):
                f = figdir / f"{kind}_{scene}.{ext}"
                assert f.is_file() and f.stat().st_size > 1000, f
    assert (figdir / "bvh_build.png").is_file() and (figdir / "bvh_build.svg").is_file()
    # One main run per scene and variant, with the first frame saved.
    for scene in TINY_SCENES:
        for v in VARIANTS:
            j = json.loads((out / "runs" / scene / "main" / f"{v.slug}.json").read_text())
            assert j["method"] == v.method and j["frame_count"] == 3
            assert j["params"]["film.jitter"] is False
            for k, val in v.sets:
                got = j["params"][k]
                if isinstance(got, float):  # a real key: the value set, as a number ("16" reads 16.0)
                    assert got == float(val), (k, got, val)
                else:
                    assert (json.dumps(got) if isinstance(got, bool) else str(got)) == val
            assert len(j["frames"]) == 3 and all("rmse" in f for f in j["frames"])
            assert (out / "runs" / scene / "main" / f"{v.slug}_f0001.exr").is_file()
        for boxes in ("simple", "visibility"):
            j = json.loads((out / "runs" / scene / "bvh" / f"boxes_{boxes}.json").read_text())
            assert j["params"]["bvh.boxes"] == boxes and "bvh_build_ms" in j
    # Every render's command is in commands.txt.
    commands = [shlex.split(line) for line in (out / "commands.txt").read_text().splitlines()
                if line and not line.startswith("#")]
    tails = {tuple(c[1:]) for c in commands}
    for jp in (out / "runs").glob("*/*/*.json"):
        assert tuple(json.loads(jp.read_text())["command"][1:]) in tails, jp
    # Self-contained report: data URIs only, every figure embedded.
    html = (out / "report.html").read_text()
    assert "http://" not in html and "https://" not in html
    srcs = re.findall(r"""src=['"]([^'"]{0,30})""", html)
    assert srcs and all(s.startswith("data:image/") for s in srcs)
    assert html.count("<img") >= len(TINY_SCENES) * (len(FIGS_PER_SCENE) + 1 + 2 * len(VARIANTS)) + 1
    summ = json.loads((out / "summary.json").read_text())
    assert [s["scene"] for s in summ["scenes"]] == list(TINY_SCENES)
    assert summ["seeds"] == [1, 2]
    for s in summ["scenes"]:
        assert set(s["bias"]) == {v.label for v in VARIANTS}
        for b in s["bias"].values():
            assert np.isfinite(b["rel_bias"]) and b["seeds"] == 2 and len(b["per_seed"]) == 2
            assert b["rel_bias"] == pytest.approx(np.mean(b["per_seed"]))
            assert b["half_width"] > 0 and b["biased"] == (abs(b["rel_bias"]) > b["half_width"])
        for r in s["runs"]:
            assert r["seeds"] == [1, 2]
            assert r["rmse_final_mean"] == pytest.approx(np.mean(r["rmse_final_per_seed"]))
            assert r["relmse_final_mean"] > 0 and 0 < r["flip_final"] < 1 and 0 < r["flip_first"] < 1
            # Each FLIP is the one cached for the first seed's image (what a resume pass reads).
            slug = next(v.slug for v in VARIANTS if v.label == r["label"])
            for key, name in (("flip_final", f"{slug}.exr"), ("flip_first", f"{slug}_f0001.exr")):
                cached = out / "cache" / "flip" / "runs" / s["scene"] / "main" / f"{name}.json"
                assert json.loads(cached.read_text())["flip"] == r[key], cached
            assert set(r["equal_time"]) == set(r["equal_time_measured"]) == {"0.01 s", "0.05 s", "0.2 s"}
            cost = r["frame_cost_ms"]
            assert 0 < cost["later"] and 0 < cost["first"] and 0 <= cost["setup"]
            assert len(r["rmse_curve_mean"]) == 3
            assert r["rmse_curve_mean"][-1] == pytest.approx(r["rmse_final_mean"], rel=1e-9)
    # A scene's runs seed by seed: every first-seed render before the scene's second-seed ones.
    renders = [c for c in commands if c[1:2] == ["render"]]
    for scene in TINY_SCENES:
        seeds = [int(c[c.index("--seed") + 1]) for c in renders if c[2] == scene and "--seed" in c]
        assert seeds and seeds == sorted(seeds), (scene, seeds)
    # The second seed's runs: their own folder, --seed 2, another image.
    for scene in TINY_SCENES:
        for v in VARIANTS[:3]:
            a = json.loads((out / "runs" / scene / "main" / f"{v.slug}.json").read_text())
            b = json.loads((out / "runs" / scene / "main" / "seed2" / f"{v.slug}.json").read_text())
            assert a["seed"] == 1 and b["seed"] == 2 and a["rmse"] != b["rmse"]
    assert "Equal time" in html and html.index("Equal time") < html.index("Summary: error at the last frame")
    # The first-frame comparison: seed 3 renders frame 1 alone (the tiny preset's first_seeds),
    # beside the main runs' frame 1 of seeds 1 and 2.
    assert summ["first_seeds"] == [1, 2, 3]
    assert "First frame over 3 seeds" in html and "worst seed" in html
    for scene, s in zip(TINY_SCENES, summ["scenes"]):
        ff = s["first_frame"]
        assert ff["best_unbiased"] == BEST_UNBIASED and set(ff["runs"]) == {v.label for v in VARIANTS}
        for v in VARIANTS:
            f = ff["runs"][v.label]
            alone = json.loads((out / "runs" / scene / "first" / "seed3" / f"{v.slug}.json").read_text())
            assert alone["seed"] == 3 and alone["frame_count"] == 1 and alone["params"]["film.jitter"] is False
            run = next(r for r in s["runs"] if r["label"] == v.label)
            assert f["seeds"] == [1, 2, 3]
            main2 = json.loads((out / "runs" / scene / "main" / "seed2" / f"{v.slug}.json").read_text())
            assert f["rmse"] == [run["rmse_first"], main2["frames"][0]["rmse"], alone["rmse"]]
            assert f["mean"] == pytest.approx(np.mean(f["rmse"])) and f["ci95"][0] <= f["mean"] <= f["ci95"][1]
            assert f["median"] == np.median(f["rmse"]) and f["max"] == max(f["rmse"])
            assert f["rmse"][f["seeds"].index(f["max_seed"])] == f["max"]
            if v.label != BEST_UNBIASED:
                vs = ff["best_unbiased_vs"][v.label]
                assert vs["pairs"] == 3 and vs["ratio"] == pytest.approx(ff["runs"][BEST_UNBIASED]["mean"] / f["mean"])
        assert BEST_UNBIASED not in ff["best_unbiased_vs"]
    # The same numbers as CSV: every main run's frames, every first-frame seed, a row per method.
    curves = list(csv.DictReader(open(out / "curves.csv")))
    assert len(curves) == len(TINY_SCENES) * len(VARIANTS) * 2 * 3
    row = next(c for c in curves if c["scene"] == TINY_SCENES[1] and c["method"] == "ris" and c["seed"] == "2"
               and c["frame"] == "3")
    j = json.loads((out / "runs" / TINY_SCENES[1] / "main" / "seed2" / "ris.json").read_text())
    assert float(row["rmse"]) == j["frames"][2]["rmse"] and float(row["frame_ms"]) == j["frames"][2]["ms"]
    firsts = list(csv.DictReader(open(out / "first_frame.csv")))
    assert len(firsts) == len(TINY_SCENES) * len(VARIANTS) * 3
    methods = {(m["scene"], m["method"]): m for m in csv.DictReader(open(out / "methods.csv"))}
    assert len(methods) == len(TINY_SCENES) * len(VARIANTS)
    def num(cell):  # a CSV cell: empty for none
        return None if cell == "" else float(cell)

    for s in summ["scenes"]:
        for r in s["runs"]:
            m = methods[(s["scene"], r["label"])]
            assert num(m["rmse_final_mean"]) == r["rmse_final_mean"]
            assert num(m["rmse_equal_time_0.05s"]) == r["equal_time"]["0.05 s"]
            assert num(m["first_frame_mean"]) == s["first_frame"]["runs"][r["label"]]["mean"]
            assert num(m["first_frame_max"]) == s["first_frame"]["runs"][r["label"]]["max"]
            assert (m["best_unbiased_ratio"] == "") == (r["label"] == BEST_UNBIASED)


def test_resume_skips_completed_runs(tiny_study: Path):
    out = tiny_study
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.json")}
    assert cli.main(study_args(out, *SEEDS)) == 0
    stats = read_stats(out)
    assert stats["rendered"] == 0 and stats["skipped"] == len(before) + len(TINY_SCENES)
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.json")} == before
    # A run whose JSON is gone (an interrupted run) is rendered again, and only that one.
    victim = out / "runs" / TINY_SCENES[0] / "main" / "seed2" / "ris.json"
    victim.unlink()
    assert cli.main(study_args(out, *SEEDS)) == 0
    assert read_stats(out)["rendered"] == 1 and victim.is_file()
    # A first-frame run gone: --report-only says which and how to do without, then a run
    # renders it again.
    victim = out / "runs" / TINY_SCENES[0] / "first" / "seed3" / "ris.json"
    victim.unlink()
    proc = subprocess.run([sys.executable, "-m", "restir_study.cli", *study_args(out, *SEEDS), "--report-only"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and str(victim) in proc.stderr and "--first-seeds 0" in proc.stderr
    assert cli.main(study_args(out, *SEEDS)) == 0
    assert read_stats(out)["rendered"] == 1 and victim.is_file()


def test_rmse_from_images_matches_renderer(tiny_study: Path):
    checked = 0
    for jp in main_jsons(tiny_study):
        j = json.loads(jp.read_text())
        ref_path = (tiny_study / j["reference"]).resolve()
        ref = read_exr(ref_path)
        final = read_exr(jp.with_suffix(".exr"))
        assert rmse(final, ref) == pytest.approx(j["rmse"], rel=1e-6, abs=1e-12)
        first = read_exr(jp.with_name(jp.stem + "_f0001.exr"))
        assert rmse(first, ref) == pytest.approx(j["frames"][0]["rmse"], rel=1e-6, abs=1e-12)
        assert j["frames"][-1]["rmse"] == pytest.approx(j["rmse"], rel=1e-9)
        checked += 1
    assert checked == len(TINY_SCENES) * len(VARIANTS)


def _timed_run(frame_ms, rmse, setup=10.0):
    """A RunResult of a made-up run JSON: its frames' ms and RMSE, its set-up."""
    frames = [{"frame": i + 1, "ms": ms, "rmse": e} for i, (ms, e) in enumerate(zip(frame_ms, rmse))]
    return RunResult(None, {"timings_ms": {"build": setup}, "frames": frames})


def test_frame_cost_rides_out_a_burst_of_load():
    # Two seeds of 10 frames, frame 1 dearer (first touches); the second seed's frames 3-6 ran
    # under a burst of load, 4x slower.
    e = [1.0 / (i + 1) for i in range(10)]
    a = _timed_run([30.0] + [20.0] * 9, e)
    b = _timed_run([34.0, 20.0, 80.0, 80.0, 80.0, 80.0, 20.0, 20.0, 20.0, 20.0], [x * 1.1 for x in e], setup=14.0)
    cost = FrameCost.of([a, b])
    assert (cost.setup, cost.first, cost.later) == (12.0, 32.0, 20.0)  # medians; later over 18 frames
    assert cost.wall_ms(1) == 44.0 and cost.wall_ms(10) == 44.0 + 9 * 20.0
    assert cost.frames_within(43.9, 10) == 0 and cost.frames_within(44.0, 10) == 1
    assert cost.frames_within(44.0 + 4 * 20.0, 10) == 5 and cost.frames_within(1e9, 10) == 10
    # Equal time: the seeds' mean RMSE at the frame the model says is done (frame 5 here), where
    # each run's own clock would put the slow seed at frame 2.
    t = (44.0 + 4 * 20.0 + 1.0) / 1000.0
    assert rmse_at_equal_time([a, b], t) == pytest.approx((e[4] + 1.1 * e[4]) / 2)
    assert b.rmse_within(t) == pytest.approx(1.1 * e[1])
    assert rmse_at_equal_time([a, b], 0.040) is None
    # One frame each: the later frames' cost is the first's.
    assert FrameCost.of([_timed_run([5.0], [1.0])]).later == 5.0


def test_paired_ratio_interval_keeps_the_pairs():
    # Seeds of very different difficulty (a log-normal spread), the same for both methods, one
    # method 0.5x the other within 1%: paired, the interval is narrow around 0.5; resampling
    # the two lists apart it would be about as wide as the spread.
    rng = np.random.default_rng(5)
    b = np.exp(rng.normal(0.0, 0.8, 40))
    a = 0.5 * b * (1 + 0.01 * rng.standard_normal(40))
    r = paired_ratio_interval(list(a), list(b))
    assert r["ratio"] == pytest.approx(a.mean() / b.mean()) and r["pairs"] == 40
    lo, hi = r["ci95"]
    assert lo <= r["ratio"] <= hi and hi - lo < 0.01
    # An exact multiple: the interval is the point.
    r = paired_ratio_interval([2.0, 4.0, 6.0], [1.0, 2.0, 3.0])
    assert r["ratio"] == pytest.approx(2.0) and r["ci95"] == pytest.approx([2.0, 2.0])
    # One pair: no interval; unequal lengths: an error.
    assert paired_ratio_interval([1.0], [2.0]) == {"ratio": 0.5, "ci95": None, "pairs": 1}
    with pytest.raises(ValueError):
        paired_ratio_interval([1.0, 2.0], [1.0])


def test_bootstrap_mean_interval_matches_the_normal_one():
    # 2,000 normal values: the percentile interval is mean +- 1.96 s / sqrt(n) within 10% of its
    # half-width (the bootstrap's own error at 4,000 resamples is about 2%).
    rng = np.random.default_rng(9)
    x = rng.normal(3.0, 2.0, 2000)
    lo, hi = bootstrap_mean_interval(list(x))
    half = 1.96 * x.std(ddof=1) / np.sqrt(len(x))
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1) and (lo + hi) / 2 == pytest.approx(x.mean(), abs=0.1 * half)
    assert bootstrap_mean_interval([1.0]) is None


def test_bias_interval():
    # Two seeds at +1% and +3%, reference error 0.1%: t(1 dof) = 12.706, s = 1.414%.
    b = bias_interval([0.01, 0.03], 0.001)
    assert b["rel_bias"] == pytest.approx(0.02)
    assert b["half_width"] == pytest.approx(np.hypot(12.706 * 0.0141421356 / np.sqrt(2), 1.96 * 0.001), rel=1e-6)
    assert b["biased"] is False  # the interval (about +-12.7%) holds zero
    # Many seeds close together far from zero: biased.
    assert bias_interval([0.05 + 0.001 * k for k in range(8)], 0.001)["biased"] is True
    # One seed: only the reference's error.
    one = bias_interval([0.004], 0.001)
    assert one["half_width"] == pytest.approx(0.00196) and one["biased"] is True


def test_flip_error():
    rng = np.random.default_rng(3)
    ref = rng.random((24, 32, 3)).astype(np.float32)
    assert flip_error(ref, ref) == pytest.approx(0.0, abs=1e-6)
    noisy = np.clip(ref + rng.normal(0, 0.2, ref.shape), 0, None).astype(np.float32)
    worse = np.clip(ref + rng.normal(0, 0.6, ref.shape), 0, None).astype(np.float32)
    assert 0 < flip_error(noisy, ref) < flip_error(worse, ref) < 1


def test_flip_cache(tmp_path: Path, monkeypatch):
    """The cached FLIP is the computed one; it is reused only while image, reference and
    flip-evaluator are the same, and a damaged cache file is recomputed, not trusted."""
    import restir_study.results as results
    rng = np.random.default_rng(4)
    ref = rng.random((24, 32, 3)).astype(np.float32)
    img = np.clip(ref + rng.normal(0, 0.3, ref.shape), 0, None).astype(np.float32)
    ref_path, img_path = tmp_path / "ref.exr", tmp_path / "img.exr"
    write_exr(ref_path, ref)
    write_exr(img_path, img)
    cache = tmp_path / "cache" / "img.exr.json"
    computed: list[int] = []
    real = results.flip_error
    monkeypatch.setattr(results, "flip_error", lambda a, b: computed.append(1) or real(a, b))
    value = cached_flip_error(img_path, ref_path, read_exr(ref_path), cache)
    assert value == pytest.approx(real(read_exr(img_path), ref), abs=0) and len(computed) == 1 and cache.is_file()
    assert cached_flip_error(img_path, ref_path, read_exr(ref_path), cache) == value and len(computed) == 1
    # Another image in the same file: recomputed.
    write_exr(img_path, np.clip(ref + rng.normal(0, 0.6, ref.shape), 0, None).astype(np.float32))
    other = cached_flip_error(img_path, ref_path, read_exr(ref_path), cache)
    assert len(computed) == 2 and other > value
    # Another reference, another flip-evaluator version, a damaged file: recomputed.
    write_exr(ref_path, ref * 1.5)
    cached_flip_error(img_path, ref_path, read_exr(ref_path), cache)
    assert len(computed) == 3
    monkeypatch.setattr(results, "_flip_version", lambda: "0.0-other")
    cached_flip_error(img_path, ref_path, read_exr(ref_path), cache)
    assert len(computed) == 4
    cache.write_text('{"flip": 0.5, "image_sha')
    cached_flip_error(img_path, ref_path, read_exr(ref_path), cache)
    assert len(computed) == 5 and json.loads(cache.read_text())["flip"] != 0.5
    assert not list(tmp_path.rglob("*.tmp"))


def test_relative_bias_definition():
    ref = np.full((2, 3, 3), 2.0, dtype=np.float32)
    img = ref * 1.1
    assert relative_bias(img, ref) == pytest.approx(0.1)
    assert rmse(img, ref) == pytest.approx(0.2)


def test_reference_cache_key_follows_the_scene(tmp_path: Path):
    if not restir_bin().is_file():
        pytest.skip("no renderer binary")
    study = Study(get_preset("tiny"), tmp_path / "tiny", restir_bin(), progress=False, log=lambda m: None)

    def key(scene, **sets):
        sets = {"film.jitter": "false", **{k.replace("_", "."): str(v) for k, v in sets.items()}}
        return study.reference_key(SceneInstance(scene, sets, scene))

    base = key("mess")
    assert key("mess") == base                                  # stable
    assert key("mess", scene_seed=2) != base                    # another scene: another key
    assert key("mess", scene_emitters=100) != base
    assert key("mess", scene_seed=2) != key("mess", scene_emitters=100)
    assert key("monkey") != base
    # The key changes with the resolution and the reference parameters too.
    other = Study(get_preset("quick"), tmp_path / "quick", restir_bin(), progress=False, log=lambda m: None)
    assert other.reference_key(SceneInstance("mess", {"film.jitter": "false"}, "mess")) != base


def test_changed_scene_gets_its_own_reference(tiny_study: Path, tmp_path: Path):
    """A scene key given on the command line reaches the probe, the reference and every run."""
    out = tmp_path / "seed2"
    args = ["--preset", "tiny", "--scenes", "monkey", "--methods", "power", "--set", "scene.seed=2",
            "--out", str(out), "--refcache", str(tiny_study.parent / "refcache"), "--restir", str(restir_bin()),
            "--no-progress"]
    assert cli.main(args) == 0
    j = json.loads((out / "runs" / "monkey" / "main" / "power.json").read_text())
    assert j["params"]["scene.seed"] == 2
    ref_dir = (out / j["reference"]).resolve().parent
    base = json.loads((tiny_study / "runs" / "monkey" / "main" / "power.json").read_text())
    assert ref_dir != (tiny_study / base["reference"]).resolve().parent
    assert json.loads((ref_dir / "ref.json").read_text())["scene"]["hash"] == j["scene"]["hash"] != base["scene"]["hash"]


def test_threshold_sweep(tmp_path: Path):
    if not restir_bin().is_file():
        pytest.skip("no renderer binary")
    out = tmp_path / "sweep"
    args = ["--preset", "tiny", "--scenes", "monkey", "--methods", "restir-bvh[truncated],power",
            "--set", "bvh.threshold=0.001,0.1", "--out", str(out), "--restir", str(restir_bin()), "--no-progress"]
    assert cli.main(args) == 0
    runs = sorted(p.name for p in (out / "runs" / "monkey" / "main").glob("*.json"))
    assert runs == sorted(["power.json", f"{slugify('restir-bvh[truncated] bvh.threshold=0.001')}.json",
                           f"{slugify('restir-bvh[truncated] bvh.threshold=0.1')}.json"])
    for v in ("0.001", "0.1"):
        j = json.loads((out / "runs" / "monkey" / "main" / f"{slugify('restir-bvh[truncated] bvh.threshold=' + v)}.json")
                       .read_text())
        assert j["params"]["bvh.threshold"] == pytest.approx(float(v))
    assert (out / "figures" / "sweep_bvh.threshold.png").is_file()
    # The swept method still gets an unswept bias run at the preset's values.
    assert (out / "runs" / "monkey" / "bias" / "restir-bvh_truncated.json").is_file()


def test_bad_input_exits_2(tmp_path: Path):
    if not restir_bin().is_file():
        pytest.skip("no renderer binary")
    base = ["--preset", "tiny", "--scenes", "monkey", "--out", str(tmp_path / "x"), "--restir", str(restir_bin()),
            "--no-progress"]
    assert cli.main(base + ["--set", "no.such_key=1"]) == 2
    assert cli.main(base + ["--methods", "nonsense"]) == 2
    assert cli.main(["--preset", "tiny", "--restir", str(tmp_path / "missing")]) == 2
    assert cli.main(base + ["--first-seeds", "-1"]) == 2
    assert cli.main(["--preset", "dynamic-tiny", "--first-seeds", "4", "--out", str(tmp_path / "d"), "--restir",
                     str(restir_bin()), "--no-progress"]) == 2
    assert not (tmp_path / "d").exists()  # refused before anything is made


def test_methods_take_labels_with_commas():
    # A variant label's own commas (restir[biased,spatial]) do not split the --methods list.
    assert cli._csv("ris, restir[biased,spatial],restir-bvh[adaptive+bsdf-near,spatial]") == [
        "ris", "restir[biased,spatial]", "restir-bvh[adaptive+bsdf-near,spatial]"]
    picked = [v.label for v in cli.select_variants(cli._csv("restir[biased,spatial],ris"), VARIANTS)]
    assert picked == ["ris", "restir[biased,spatial]"]


def test_console_script_help():
    exe = Path(sys.executable).with_name("restir-study")
    if not exe.is_file():
        pytest.skip("restir-study console script not installed in this environment")
    r = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "--preset" in r.stdout and "poster" in r.stdout


def test_dynamic_preset_measures_each_frame(tmp_path: Path):
    """The moving-lights preset: one reference per frame, per-frame RMSE and temporal stability."""
    out = tmp_path / "dyn"
    rc = cli.main(["--preset", "dynamic-tiny", "--methods", "restir[unbiased],power", "--scenes", "fairground",
                   "--out", str(out), "--restir", str(restir_bin()), "--no-progress"])
    assert rc == 0
    refs = sorted(p for p in (tmp_path / "refcache").glob("*/ref_*.exr") if not p.name.endswith(".var.exr"))
    assert [p.name for p in refs] == ["ref_1.exr", "ref_2.exr", "ref_3.exr"]
    assert json.loads(refs[1].with_suffix(".json").read_text())["frame"] == 2
    summ = json.loads((out / "summary.json").read_text())
    assert summ["dynamic"] is True
    runs = {r["label"]: r for r in summ["scenes"][0]["runs"]}
    for label in ("restir[unbiased]", "power"):
        r = runs[label]
        assert r["temporal_rmse_mean"] is not None and r["temporal_rmse_mean"] > 0
        assert r["rmse_per_frame_mean"] is not None and r["rmse_per_frame_mean"] > 0
        assert r["median_update_ms"] > 0
    assert runs["restir[unbiased]"]["light_update_ms"] is not None
    # Each frame is measured against its own pose's reference: frame 3's RMSE is its JSON's.
    j = json.loads((out / "runs" / "fairground" / "main" / "restir_unbiased.json").read_text())
    assert [f["frame"] for f in j["frames"] if "temporal_rmse" in f] == [2, 3]
    html_text = (out / "report.html").read_text()
    assert "id='moving'" in html_text and "temporal_fairground" in html_text


def test_report_is_light_with_exr_links(tiny_study: Path):
    """Previews in the page (JPEG renders, 256-colour PNG figures), full-resolution EXRs linked."""
    import base64
    import io

    from PIL import Image

    out = tiny_study
    text = (out / "report.html").read_text()
    uris = re.findall(r"src='data:(image/[a-z+]+);base64,([A-Za-z0-9+/=]+)'", text)
    kinds = {k for k, _ in uris}
    assert kinds == {"image/jpeg", "image/png"}, kinds
    for kind, data in uris:
        im = Image.open(io.BytesIO(base64.b64decode(data)))
        assert im.format == ("JPEG" if kind == "image/jpeg" else "PNG")
        if kind == "image/png":
            assert im.mode == "P", "figures are palette PNGs"
    links = re.findall(r"<a href='([^']+\.exr)'>", text)
    assert len(links) >= len(TINY_SCENES) * (1 + 2 * len(VARIANTS))
    for rel in links:
        assert (out / rel).resolve().is_file(), rel


def test_peer_preset_runs_mitsuba_beside_the_renderer(tmp_path: Path):
    """`mitsuba[direct]` (Mitsuba 3, hide_emitters) against reflected-only renders and references;
    resumes like the renderer's runs; refused outside the peer presets."""
    pytest.importorskip("mitsuba")
    out = tmp_path / "peer"
    args = ["--preset", "peer-tiny", "--scenes", "cornell", "--methods", "restir[biased],mitsuba[direct]",
            "--out", str(out), "--restir", str(restir_bin()), "--no-progress"]
    assert cli.main(args) == 0
    summ = json.loads((out / "summary.json").read_text())
    runs = {r["label"]: r for r in summ["scenes"][0]["runs"]}
    assert set(runs) == {"restir[biased]", "mitsuba[direct]"}
    for r in runs.values():
        assert r["rmse_final_mean"] is not None and np.isfinite(r["rmse_final_mean"]) and r["rmse_final_mean"] > 0
    mj = json.loads((out / "runs" / "cornell" / "main" / "mitsuba_direct.json").read_text())
    assert mj["mitsuba"]["integrator"] == "direct" and mj["mitsuba"]["hide_emitters"] is True
    assert mj["aov"] == "reflected" and len(mj["frames"]) == 3
    # Its frame 1 alone with seed 2 (peer-tiny's first_seeds), in the first-frame comparison.
    mj2 = json.loads((out / "runs" / "cornell" / "first" / "seed2" / "mitsuba_direct.json").read_text())
    assert len(mj2["frames"]) == 1 and mj2["frames"][0]["rmse"] > 0
    ff = summ["scenes"][0]["first_frame"]["runs"]["mitsuba[direct]"]
    assert ff["seeds"] == [1, 2] and ff["rmse"] == [mj["frames"][0]["rmse"], mj2["frames"][0]["rmse"]]
    rj = json.loads((out / "runs" / "cornell" / "main" / "restir_biased.json").read_text())
    assert rj["aov"] == "reflected" and rj["params"]["film.jitter"] is True
    # The reference is of reflected light only: the light (radiance 17, 12, 4) does not show in it,
    # where a full image has it.
    ref = read_exr(out / mj["reference"])
    assert ref[..., 0].max() < 5
    full_ref = sorted((tmp_path / "refcache").glob("*/ref.exr"))
    assert len(full_ref) == 1 and ref.shape == read_exr(full_ref[0]).shape
    commands = (out / "commands.txt").read_text()
    assert "-m restir_study.mitsuba_peer" in commands and "--aov reflected" in commands
    # Resume: nothing runs again.
    assert cli.main(args) == 0
    assert read_stats(out)["rendered"] == 0
    # Outside the peer presets the peer is refused (its images hold reflected light only).
    bad = ["--preset", "tiny", "--scenes", "cornell", "--methods", "mitsuba[direct]", "--out", str(tmp_path / "bad"),
           "--restir", str(restir_bin()), "--no-progress"]
    assert cli.main(bad) == 2


def test_ray_study_gives_the_local_summary(tmp_path: Path):
    """`--ray` on a local Ray cluster: the references and renders run as Ray tasks in scratch
    folders and come back; every error figure equals the local study's; resume skips."""
    ray = pytest.importorskip("ray")
    base = ["--preset", "tiny", "--scenes", "cornell,mess", "--methods", "power,restir[biased]",
            "--restir", str(restir_bin()), "--no-progress"]
    assert cli.main(base + ["--out", str(tmp_path / "local" / "out")]) == 0
    try:
        assert cli.main(base + ["--out", str(tmp_path / "ray" / "out"), "--ray"]) == 0
        assert read_stats(tmp_path / "ray" / "out")["rendered"] > 0
        assert cli.main(base + ["--out", str(tmp_path / "ray" / "out"), "--ray"]) == 0  # resume
        assert read_stats(tmp_path / "ray" / "out")["rendered"] == 0
    finally:
        ray.shutdown()
    a = json.loads((tmp_path / "local" / "out" / "summary.json").read_text())
    b = json.loads((tmp_path / "ray" / "out" / "summary.json").read_text())
    keys = ("rmse_first_mean", "rmse_final_mean", "relmse_first_mean", "relmse_final_mean", "flip_first", "flip_final",
            "nan_count")
    assert [s["scene"] for s in a["scenes"]] == [s["scene"] for s in b["scenes"]]
    for sa, sb in zip(a["scenes"], b["scenes"]):
        assert sa["hash"] == sb["hash"] and sa["reference"]["noise_floor"] == sb["reference"]["noise_floor"]
        assert [r["label"] for r in sa["runs"]] == [r["label"] for r in sb["runs"]]
        for ra, rb in zip(sa["runs"], sb["runs"]):
            assert {k: ra[k] for k in keys} == {k: rb[k] for k in keys}, ra["label"]
        assert sa["first_frame"] == sb["first_frame"]
        for label in sa["bias"]:
            assert sa["bias"][label]["rel_bias"] == sb["bias"][label]["rel_bias"]
            assert sa["bias"][label]["per_seed"] == sb["bias"][label]["per_seed"]
    assert "(on Ray)" in (tmp_path / "ray" / "out" / "commands.txt").read_text()


def test_sweep_of_named_values(tmp_path: Path):
    # A key whose values are names (not numbers) is swept and plotted too (side by side).
    if not restir_bin().is_file():
        pytest.skip("no renderer binary")
    out = tmp_path / "named"
    args = ["--preset", "tiny", "--scenes", "monkey", "--methods", "restir-bvh[adaptive+bsdf,spatial]",
            "--set", "candidates.bsdf_rays=scene,emitters", "--out", str(out), "--restir", str(restir_bin()),
            "--no-progress"]
    assert cli.main(args) == 0
    for v in ("scene", "emitters"):
        label = "restir-bvh[adaptive+bsdf,spatial] candidates.bsdf_rays=" + v
        j = json.loads((out / "runs" / "monkey" / "main" / f"{slugify(label)}.json").read_text())
        assert j["params"]["candidates.bsdf_rays"] == v
    assert (out / "figures" / "sweep_candidates.bsdf_rays.png").is_file()


def test_study_table_prints_the_compact_tables(tiny_study: Path, tmp_path: Path):
    # scripts/study_table.py: docs/results.md's compact tables (f1 / last frame / equal time /
    # ms), one row per method with a cell per scene, from the summary's own numbers.
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, str(root / "scripts" / "study_table.py"), str(tiny_study / "summary.json")],
                         capture_output=True, text=True, check=True).stdout
    summary = json.loads((tiny_study / "summary.json").read_text())
    frames = summary["frames"]
    for scene in summary["scenes"]:
        head = [line for line in out.splitlines() if line.startswith("| method |") and f"`{scene['scene']}`" in line]
        assert head and any(f"f1 / f{frames} / equal time / ms" in h for h in head), scene["scene"]
    run = next(r for r in summary["scenes"][0]["runs"] if r["label"] == "restir[biased]")
    row = next(line for line in out.splitlines() if line.startswith("| restir[biased] |") and " / " in line)
    assert f"{run['rmse_first_mean']:.4f}" in row or f"{run['rmse_first_mean']:.3f}" in row
    # The per-scene table gives the seeds' means too, not the first seed's run: the tiny study has
    # one seed, so a copy of its summary whose first-seed figures differ from the means tells.
    scene = summary["scenes"][0]
    run = next(r for r in scene["runs"] if r["label"] == "restir[biased]")
    run["rmse_first"], run["rmse_final"] = run["rmse_first_mean"] + 1, run["rmse_final_mean"] + 1
    changed = tmp_path / "summary.json"
    changed.write_text(json.dumps(summary))
    out = subprocess.run([sys.executable, str(root / "scripts" / "study_table.py"), str(changed)],
                         capture_output=True, text=True, check=True).stdout
    lines = out.splitlines()
    start = lines.index(next(line for line in lines if line.startswith(f"**{scene['scene']}** (reference")))
    row = next(line for line in lines[start:] if line.startswith("| restir[biased] |"))
    cells = [c.strip() for c in row.split("|")[1:-1]]
    assert cells[1] == f"{run['rmse_first_mean']:.4f}" and cells[2] == f"{run['rmse_final_mean']:.4f}", row
