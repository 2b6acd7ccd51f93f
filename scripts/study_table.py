"""Markdown tables from a study's summary.json (docs/results.md's tables are printed by this).

usage: python scripts/study_table.py results/quick/summary.json
Per scene and method: RMSE of the accumulated image at frame 1 and at the last frame (the seeds'
means), the median frame time (min-max) and the relative bias of the bias accumulation; the RMSE
at equal time (the time restir[biased] takes for its frames, by the variants' median frame
costs); the first-frame comparison over more seeds (with intervals); then the BVH build times.
"""
import json
import sys
from pathlib import Path

from restir_study.presets import display_label
from restir_study.results import FrameCost, first_frame_rows, first_frame_scenes


def fmt(x, spec=".4f"):
    return "-" if x is None else format(x, spec)


def equal_time(sc, baseline: str = "restir[biased]"):
    """Each variant's RMSE (the mean over the seeds) at the last frame it finishes within the
    time its scene's `baseline` takes for all its frames, both by their frame cost (summary.json's
    `frame_cost_ms`: the set-up, frame 1 and the later frames, medians over every seed's run;
    restir_study.results.FrameCost). A variant whose first frame ends after the budget gets
    None, with its first frame's end."""
    base = next((r for r in sc["runs"] if r["label"] == baseline), None)
    if base is None:
        return None, {}
    if "frame_cost_ms" not in base:
        raise SystemExit("summary.json has no frame_cost_ms (made by an older restir-study): run "
                         "`restir-study --report-only` with the same options to remake it")
    frames = len(base["rmse_curve_mean"])
    budget = FrameCost(**base["frame_cost_ms"]).wall_ms(frames)
    res = {}
    for r in sc["runs"]:
        if r.get("sweep") or r.get("frame_cost_ms") is None:
            continue
        cost = FrameCost(**r["frame_cost_ms"])
        n = cost.frames_within(budget, len(r["rmse_curve_mean"]))
        res[r["label"]] = (r["rmse_curve_mean"][n - 1], n) if n > 0 else (None, cost.wall_ms(1))
    return budget, res


# docs/results.md's compact tables: the many-light scenes, then the few-light ones (3 and 4
# decimals); scenes of other studies after them.
COMPACT_GROUPS = ((("city", "mess", "fairground"), 3), (("monkey", "atrium"), 4))


def compact(s, equal: dict) -> None:
    """Per method and scene: RMSE at frame 1 / the last frame / equal time (the means over the
    seeds; equal[scene] as equal_time gives it) / the median frame ms; the
    lowest of each in bold."""
    scenes = {sc["scene"]: sc for sc in s["scenes"]}
    groups = [([n for n in names if n in scenes], dec) for names, dec in COMPACT_GROUPS]
    rest = [n for n in scenes if not any(n in g for g, _ in groups)]
    groups = [(g, d) for g, d in groups + [(rest, 4)] if g]
    for names, dec in groups:
        cols = {}
        for n in names:
            sc = scenes[n]
            eq = equal[n]
            runs = [r for r in sc["runs"] if not r.get("sweep")]
            vals = {r["label"]: (r.get("rmse_first_mean", r["rmse_first"]), r.get("rmse_final_mean", r["rmse_final"]),
                                 eq.get(r["label"], (None, 0))[0], r["median_frame_ms"]) for r in runs}
            lows = [min((v[i] for v in vals.values() if v[i] is not None), default=None) for i in range(3)]
            cols[n] = (vals, lows)
        labels = list(dict.fromkeys(label for n in names for label in cols[n][0]))
        head = " | ".join(f"`{n}`" + (f" f1 / f{s['frames']} / equal time / ms" if i == 0 else "")
                          for i, n in enumerate(names))
        print(f"| method | {head} |")
        print("| --- |" + " --- |" * len(names))
        for label in labels:
            cells = []
            for n in names:
                vals, lows = cols[n]
                v = vals.get(label)
                if v is None:
                    cells.append("-")
                    continue
                parts = [("-" if x is None else (f"**{x:.{dec}f}**" if x == lows[i] else f"{x:.{dec}f}"))
                         for i, x in enumerate(v[:3])]
                cells.append(" / ".join(parts + [fmt(v[3], ".0f")]))
            print(f"| {display_label(label)} | " + " | ".join(cells) + " |")
        print()


def main() -> int:
    path = Path(sys.argv[1] if len(sys.argv) > 1 else "results/quick/summary.json")
    s = json.loads(path.read_text())
    last = s["frames"]
    print(f"preset `{s['preset']}`: {s['width']}x{s['height']}, {last} frames, bias over {s['bias_frames']} frames\n")
    equal = {}
    for sc in s["scenes"]:
        ref = sc["reference"]
        print(f"**{sc['scene']}** (reference {ref['spp']} spp, relative error {fmt(ref['rel_err'], '.3f')}, "
              f"noise floor {fmt(ref['noise_floor'])})\n")
        print(f"| method | RMSE frame 1 | RMSE frame {last} | median frame ms (min-max) | relative bias |")
        print("| --- | --- | --- | --- | --- |")
        for r in sc["runs"]:
            if r.get("sweep"):
                continue
            b = sc["bias"].get(r["label"])
            bias = "-" if b is None else f"{100 * b['rel_bias']:+.2f}% (ref ±{100 * (b['ref_err'] or 0):.2f}%)"
            # The seeds' means, as in the compact tables and the report (a summary from before
            # the seeds has the one run's figures only).
            first, final = r.get("rmse_first_mean", r["rmse_first"]), r.get("rmse_final_mean", r["rmse_final"])
            print(f"| {display_label(r['label'])} | {fmt(first)} | {fmt(final)} | "
                  f"{fmt(r['median_frame_ms'], '.0f')} ({fmt(r['min_frame_ms'], '.0f')}-{fmt(r['max_frame_ms'], '.0f')}) | {bias} |")
        print()
        budget, res = equal_time(sc)
        equal[sc["scene"]] = res
        if budget is not None:
            print(f"Equal time, {budget:.0f} ms (restir[biased]'s {last} frames, set-up included; frame costs the "
                  "medians over the seeds' runs):\n")
            print("| method | RMSE | frames done |")
            print("| --- | --- | --- |")
            best = min((v[0] for v in res.values() if v[0] is not None), default=None)
            for label, (e, n) in res.items():
                if e is None:
                    print(f"| {display_label(label)} | - | 0 (frame 1 ends at {n:.0f} ms) |")
                else:
                    mark = "**" if e == best else ""
                    print(f"| {display_label(label)} | {mark}{fmt(e)}{mark} | {n} |")
            print()
    first = first_frame_scenes(s)
    if first:
        print(f"First frame over {len(s['first_seeds'])} seeds: RMSE at frame 1, the seeds' mean "
              "[95% interval], median and worst seed; the best unbiased configuration's mean over the method's "
              "[95% interval, paired bootstrap over the seeds]:\n")
        for sc in first:
            print(f"**{sc['scene']}**\n")
            print("| method | RMSE frame 1 | median | worst seed | best unbiased / method |")
            print("| --- | --- | --- | --- | --- |")
            for label, *cells in first_frame_rows(sc):
                print(f"| {display_label(label)} | {' | '.join(cells)} |")
            print()
    compact(s, equal)
    print("| scene | BVH build ms, simple boxes | visibility boxes | relevant emitters per point (simple / visibility) |")
    print("| --- | --- | --- | --- |")
    for sc in s["scenes"]:
        simple, vis = sc["bvh"].get("simple", {}), sc["bvh"].get("visibility", {})
        print(f"| {sc['scene']} | {fmt(simple.get('bvh_build_ms'), '.1f')} | {fmt(vis.get('bvh_build_ms'), '.1f')} | "
              f"{fmt(simple.get('relevant_mean'), '.1f')} / {fmt(vis.get('relevant_mean'), '.1f')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
