"""`restir-study`: runs the ReSTIR Lab study with the `restir` renderer and writes figures and report.html.

    restir-study --preset quick|poster|tiny [--scenes city,mess] [--methods restir,restir-bvh]
                 [--set key=v1,v2,...]... [--seeds N] [--first-seeds N] [--out results/<preset>]
                 [--restir PATH] [--refcache DIR] [--no-progress] [--report-only]

--set with several comma-separated values makes one run per value (a sweep; several swept keys:
their product); a single value overrides the preset for every run whose method (or scene) knows
the key. --methods takes base methods (all their variants) or exact labels such as
restir-bvh[defensive]. Outputs under --out: runs/<scene>/{main,bias,first,bvh}/*.exr|png|json,
figures/*.png|svg, summary.json, curves.csv, first_frame.csv, methods.csv, commands.txt, report.html.
References: <refcache>/<key>/.
Exit code 2 on bad input or a failed render.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from .presets import PRESETS, get_preset, select_variants
from .runner import StudyError, Study, find_binary, parse_user_sets, repo_root


def _csv(s: str | None) -> list[str]:
    """The comma-separated items of s; commas inside [...] belong to the item (variant labels
    such as restir[biased,spatial])."""
    if not s:
        return []
    items, depth, cur = [], 0, ""
    for ch in s:
        depth += (ch == "[") - (ch == "]")
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
        else:
            cur += ch
    items.append(cur)
    return [x.strip() for x in items if x.strip()]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="restir-study", description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="presets: " + "; ".join(
                                     f"{p.name}: {p.width}x{p.height}, {p.frames} frames, bias {p.bias_frames} frames, "
                                     f"reference {p.ref_spp} spp" + (f" / rel-err {p.ref_rel_err}" if p.ref_rel_err else "")
                                     for p in PRESETS.values()))
    ap.add_argument("--preset", required=True, choices=sorted(PRESETS))
    ap.add_argument("--scenes", help="comma-separated scenes (default: the preset's five)")
    ap.add_argument("--methods", help="comma-separated methods or variant labels (default: all seven variants)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=V1[,V2...]",
                    help="renderer key; several values: one run per value (repeatable)")
    ap.add_argument("--out", help="output folder (default: results/<preset> under the repository root)")
    ap.add_argument("--refcache", help="reference cache folder (default: <out>/../refcache)")
    ap.add_argument("--restir", help="renderer binary (default: $RESTIR_BIN, else build/restir in the repository)")
    ap.add_argument("--ref-spp", type=int, help="override the preset's reference sample cap")
    ap.add_argument("--ref-rel-err", type=float, help="override the preset's reference relative error target")
    ap.add_argument("--bias-frames", type=int, help="override the preset's bias-run frame count")
    ap.add_argument("--seeds", type=int, help="independent seeds per run (default: the preset's; quick 2, poster 4)")
    ap.add_argument("--first-seeds", type=int, metavar="N",
                    help="seeds of the first-frame comparison in all: frame 1 alone with the seeds after --seeds "
                         "(default: the preset's; quick 16, poster 8, peer 8; 0 or at most --seeds: none more)")
    ap.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                    help="run the references and renders as tasks on a Ray cluster (ADDRESS, e.g. head:6379; "
                         "without one: a local cluster); the binary and scene files must exist on every node")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ap.add_argument("--report-only", action="store_true", help="do not render; fail if a run is missing")
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    t0 = time.perf_counter()
    try:
        binary = find_binary(args.restir)
        preset = get_preset(args.preset, _csv(args.scenes) or None)
        overrides = {k: v for k, v in (("ref_spp", args.ref_spp), ("ref_rel_err", args.ref_rel_err),
                                        ("bias_frames", args.bias_frames), ("seeds", args.seeds)) if v is not None}
        if any(v <= 0 for v in overrides.values()):
            raise ValueError("--ref-spp, --ref-rel-err, --bias-frames and --seeds must be positive")
        if args.first_seeds is not None:
            if args.first_seeds < 0:
                raise ValueError("--first-seeds must be 0 or more")
            if preset.dynamic and args.first_seeds > 0:
                raise ValueError(f"--first-seeds: the {preset.name} preset's lights move, so its frame 1 is one pose "
                                 "of many and it has no first-frame comparison")
            overrides["first_seeds"] = args.first_seeds
        if overrides:
            preset = dataclasses.replace(preset, **overrides)
        variants = select_variants(_csv(args.methods), preset.variants)
        user_sets = parse_user_sets(args.set)
        out = Path(args.out) if args.out else repo_root() / "results" / preset.name
        study = Study(preset, out, binary, user_sets, variants, refcache=Path(args.refcache) if args.refcache else None,
                      progress=not args.no_progress, ray=args.ray)
        study.plan()
        if args.report_only:
            for inst in study.scenes:
                study.reference_key(inst)
            stats = {"rendered": 0, "skipped": len(study.runs), "commands": len(study.executed)}
        else:
            stats = study.run()
        from .plots import make_figures
        from .report import write_report
        from .results import collect, summary, write_csvs

        scenes = collect(study)
        summ = summary(study, scenes)
        figures = make_figures(scenes, study.out, preset.crop, preset.frames, progress=not args.no_progress)
        stats["seconds_total"] = time.perf_counter() - t0
        summ["stats"] = stats
        (study.out / "summary.json").write_text(json.dumps(summ, indent=2, default=str) + "\n")
        write_csvs(study.out, scenes, summ)
        report = write_report(study.out / "report.html", summ, scenes, figures, preset, stats,
                              study.out / "commands.txt")
    except (StudyError, ValueError, FileNotFoundError) as e:
        print(f"restir-study: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("restir-study: interrupted; completed runs are kept and skipped next time", file=sys.stderr)
        return 130
    print(f"restir-study: {stats['rendered']} runs rendered, {stats['skipped']} skipped, "
          f"{stats['seconds_total']:.1f} s; report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
