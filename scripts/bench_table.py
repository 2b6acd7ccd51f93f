"""Markdown tables from the JSON files of scripts/bench.sh (every figure read from those files).

usage: python scripts/bench_table.py results/bench
"""
import json
import sys
from pathlib import Path


def load(folder: Path, name: str):
    p = folder / f"{name}.json"
    return json.loads(p.read_text()) if p.exists() else None


def loaded(folder: Path, rows):
    """(label, JSON) of the rows (label, run name) whose JSON is there."""
    for label, name in rows:
        j = load(folder, name)
        if j is not None:
            yield label, j


STAGE_KEYS = ("primary", "candidates", "temporal", "spatial", "shading")


def stages(j: dict, keys=STAGE_KEYS) -> str:
    """The run's median stage times, "a / b / c" in ms."""
    return " / ".join(f"{j['stages_median_ms'][k]:.0f}" for k in keys)


def city_table(folder: Path) -> list[str]:
    rows = [("power", "city_power"), ("ris", "city_ris"), ("restir biased", "city_restir_biased"),
            ("restir unbiased", "city_restir_unbiased"), ("restir pairwise", "city_restir_pairwise"),
            ("restir-bvh truncated", "city_restir-bvh_truncated"),
            ("restir-bvh defensive + unbiased", "city_restir-bvh_defensive"),
            ("restir-bvh truncated, visibility boxes", "city_restir-bvh_visibility")]
    base = load(folder, "city_restir_biased")
    out = ["| method | median ms (min-max) | primary | candidates | temporal | spatial | shading | "
           "limit ms | overhead | x restir biased | BVH build ms |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, j in loaded(folder, rows):
        s = j["stages_median_ms"]
        f = j["frame_ms"]
        ratio = f"{j['median_ms'] / base['median_ms']:.2f}" if base else "-"
        build = f"{j['bvh_build_ms']:.0f}" if "bvh_build_ms" in j else "-"
        out.append(f"| {label} | {j['median_ms']:.0f} ({f['min']:.0f}-{f['max']:.0f}) | {s['primary']:.0f} | "
                   f"{s['candidates']:.0f} | {s['temporal']:.0f} | {s['spatial']:.0f} | {s['shading']:.0f} | "
                   f"{j['limit_ms']:.0f} | {j['overhead_ratio']:.2f} | {ratio} | {build} |")
    return out


def fairground_table(folder: Path) -> list[str]:
    out = ["| emitters | triangles | scene load ms | Embree build ms | BVH build ms | restir-bvh median ms | "
           "candidates ms | relevant mean / max |",
           "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for n in (1000, 10000, 100000, 1000000):
        j = load(folder, f"fairground_{n}")
        if j is None:
            continue
        out.append(f"| {j['emitters']:,} | {j['triangles']:,} | {j['timings_ms']['load']:.0f} | "
                   f"{j['timings_ms']['build']:.0f} | {j['bvh_build_ms']:.0f} | {j['median_ms']:.0f} | "
                   f"{j['stages_median_ms']['candidates']:.0f} | {j['relevant_mean']:.1f} / {j['relevant_max']} |")
    return out


def scaling_table(folder: Path) -> list[str]:
    """1k against 1M emitters on fairground: the frame and its stages, and the ratio."""
    out = ["| method | 1k ms | 1M ms | 1M / 1k | stages 1k: primary / candidates / temporal / spatial / shading | "
           "stages 1M |", "| --- | --- | --- | --- | --- | --- |"]
    rows = (("restir-bvh truncated", "fairground_1000", "fairground_1000000"),
            ("restir, power", "fairground_restir_power_1000", "fairground_restir_power_1000000"),
            ("restir, tiles", "fairground_restir_tiles_1000", "fairground_restir_tiles_1000000"),
            ("restir-bvh truncated, bvh.fallback=tiles", "fairground_restir-bvh_tiles_1000",
             "fairground_restir-bvh_tiles_1000000"),
            # The "1k" column: the 1M scene's geometry with 1,000 of its bulb triangles lit.
            ("restir, tiles, 1M geometry: 1k lit against 1M", "fairground_restir_tiles_1000000_lit1000",
             "fairground_restir_tiles_1000000"),
            ("restir-bvh, bvh.fallback=tiles, 1M geometry: 1k lit against 1M",
             "fairground_restir-bvh_tiles_1000000_lit1000", "fairground_restir-bvh_tiles_1000000"))
    for label, a, b in rows:
        ja, jb = load(folder, a), load(folder, b)
        if ja and jb:
            out.append(f"| {label} | {ja['median_ms']:.0f} | {jb['median_ms']:.0f} | "
                       f"{jb['median_ms'] / ja['median_ms']:.2f} | {stages(ja)} | {stages(jb)} |")
    return out


def sources_table(folder: Path) -> list[str]:
    """The "sources" step: each candidate source's frame, stages and build time."""
    rows = (("`restir[biased]` (uniform)", "sources_restir_uniform"),
            ("`restir-bvh[truncated]`", "sources_restir-bvh_truncated"),
            ("`restir-bvh[defensive]` (generalized balance)", "sources_restir-bvh_defensive"),
            ("`restir[tiles]` (pairwise)", "sources_restir_tiles"),
            ("`restir[grid]` (pairwise)", "sources_restir_grid"),
            ("`restir[tree]` (`tree.cut=32`, pairwise)", "sources_restir_tree"),
            ("`restir-bvh[defensive,grid]` (pairwise)", "sources_restir-bvh_defensive_grid"),
            ("`restir-bvh[truncated+bsdf]` (`candidates.bsdf=4`, pairwise)", "sources_restir-bvh_truncated_bsdf"),
            ("`restir-bvh[defensive+bsdf]` (`candidates.bsdf=4`, pairwise)", "sources_restir-bvh_defensive_bsdf"),
            ("`restir-bvh[defensive+bsdf,spatial]` (`reuse.temporal=false`)",
             "sources_restir-bvh_defensive_bsdf_spatial"),
            ("`restir-bvh[adaptive+bsdf,spatial]` (`bvh.mode=adaptive`)", "sources_restir-bvh_adaptive_bsdf_spatial"),
            ("`restir-bvh[adaptive+bsdf-near,spatial]` (`candidates.bsdf_near=4`)",
             "sources_restir-bvh_adaptive_bsdf_near_spatial"))
    out = ["| variant | median frame ms | candidates / temporal / spatial ms | build ms (`bvh_build_ms` / `tree_build_ms` / "
           "`emitter_tracer_build_ms`) |",
           "| --- | --- | --- | --- |"]
    for label, j in loaded(folder, rows):
        s = j["stages_median_ms"]
        builds = " / ".join(f"{j[k]:.1f}" if k in j else "-"
                            for k in ("bvh_build_ms", "tree_build_ms", "emitter_tracer_build_ms"))
        out.append(f"| {label} | {j['median_ms']:.0f} | {s['candidates']:.0f} / {s['temporal']:.0f} / "
                   f"{s['spatial']:.0f} | {builds} |")
    return out


def compare_table(folder: Path) -> list[str]:
    """The "compare" step: per round, base and new median ms and new / base; then the median ratio."""
    out = ["| method | round | base median ms | new median ms | new / base | base stages: candidates / spatial / shading | new stages: candidates / spatial / shading |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    for label, method in (("restir biased", "restir_biased"), ("restir-bvh truncated", "restir-bvh_truncated")):
        ratios = []
        round_ = 1
        while (b := load(folder, f"compare_base_{method}_{round_}")) and (n := load(folder, f"compare_new_{method}_{round_}")):
            r = n["median_ms"] / b["median_ms"]
            ratios.append(r)
            keys = ("candidates", "spatial", "shading")
            out.append(f"| {label} | {round_} | {b['median_ms']:.0f} | {n['median_ms']:.0f} | {r:.2f} | "
                       f"{stages(b, keys)} | {stages(n, keys)} |")
            round_ += 1
        if ratios:
            ratios.sort()
            out.append(f"| {label} | median of {len(ratios)} | | | **{ratios[len(ratios) // 2]:.2f}** | | |")
    return out


SIMD_METHODS = (("power", "power"), ("ris", "ris"), ("restir biased", "restir_biased"),
                ("restir pairwise", "restir_pairwise"), ("restir unbiased", "restir_unbiased"),
                ("restir-bvh truncated", "restir-bvh_truncated"))


def simd_median(folder: Path, target: str, method: str):
    """The median over rounds of the "simd" step's runs of one target and method (None: not run)."""
    runs = []
    round_ = 1
    while (j := load(folder, f"simd_{target}_{method}_{round_}")) is not None:
        runs.append(j)
        round_ += 1
    if not runs:
        return None
    runs.sort(key=lambda j: j["median_ms"])
    return runs[len(runs) // 2]


def simd_tables(folder: Path) -> list[str]:
    """The "simd" step: one table per target, then the ratios the targets are judged by."""
    targets = [t for t in ("avx512", "avx2", "sse4", "ssse3", "scalar") if simd_median(folder, t, "power")]
    out = []
    for t in targets:
        power = simd_median(folder, t, "power")
        out += [f"**{t}** (`RESTIR_SIMD={t}`):", "",
                "| method | median ms | primary / candidates / temporal / spatial / shading | limit ms | overhead | "
                "x power |", "| --- | --- | --- | --- | --- | --- |"]
        for label, method in SIMD_METHODS:
            j = simd_median(folder, t, method)
            if j is None:
                continue
            out.append(f"| {label} | {j['median_ms']:.0f} | {stages(j)} | {j['limit_ms']:.0f} | "
                       f"{j['overhead_ratio']:.2f} | {j['median_ms'] / power['median_ms']:.2f} |")
        out.append("")
    if targets:
        out += ["| method | " + " | ".join(f"{t} / {targets[0]}" for t in targets[1:]) + " |",
                "| --- |" + " --- |" * (len(targets) - 1)]
        for label, method in SIMD_METHODS:
            best = simd_median(folder, targets[0], method)
            if best is None:
                continue
            cells = []
            for t in targets[1:]:
                j = simd_median(folder, t, method)
                cells.append(f"{j['median_ms'] / best['median_ms']:.2f}" if j else "-")
            out.append(f"| {label} | " + " | ".join(cells) + " |")
    return out


def main() -> int:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "results/bench")
    any_city = load(folder, "city_restir_biased") or load(folder, "city_power")
    if any_city:
        print(f"city {any_city['width']}x{any_city['height']}, {any_city['timed_frames']} timed frames "
              f"after {any_city['warmup']} warm-up, {any_city['threads_used']} threads:\n")
        print("\n".join(city_table(folder)) + "\n")
    if load(folder, "compare_base_restir_biased_1"):
        print("compare (city 1920x1080, base and new builds interleaved):\n")
        print("\n".join(compare_table(folder)) + "\n")
    if load(folder, "simd_avx512_power_1") or load(folder, "simd_avx2_power_1"):
        print("city 1920x1080 per SIMD target (one binary, the target pinned):\n")
        print("\n".join(simd_tables(folder)) + "\n")
    src = load(folder, "sources_restir_uniform")
    if src:
        print(f"candidate sources, city {src['width']}x{src['height']}:\n")
        print("\n".join(sources_table(folder)) + "\n")
    fg = load(folder, "fairground_1000")
    if fg:
        print(f"fairground {fg['width']}x{fg['height']}, restir-bvh truncated:\n")
        print("\n".join(fairground_table(folder)) + "\n")
    if load(folder, "fairground_restir_tiles_1000"):
        print("fairground 1k against 1M emitters:\n")
        print("\n".join(scaling_table(folder)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
