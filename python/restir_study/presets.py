"""Study presets and method variants.

A *variant* is one renderer method plus the `--set` keys that select it (e.g. `restir-bvh` with
`bvh.mode=defensive` and `reuse.weights=unbiased`); its label, like `restir-bvh[defensive]`, names
it in the figures, tables and file names.

Presets (all renders and references use `film.jitter=false`: pixel centres):

* ``poster``: 1920x1080, 20 frames, M=32 candidates, k=8 spatial neighbours, radius 5 px; the 20
  frames of each run are also its timing frames; bias runs accumulate 200 frames; reference
  `--rel-err 0.005` capped at 4096 spp (about an hour per scene on 2 cores at 1080p: the
  reference dominates the poster run; its noise floor is drawn in the RMSE figures).
* ``quick``: 480x270, the same methods, scenes and frames; the bias is measured on the main
  runs (20 frames: no extra bias runs, to stay within 10 minutes on 2 cores);
  reference `--rel-err 0.01` capped at 256 spp (docs/usage.md, and the report).
* ``tiny``: 64x36, 3 frames, bias runs of 6 frames, 32 spp reference: for the tests only.
* ``peer``: "is this better than what I would use instead?": the quick preset's size and scenes,
  the methods against Mitsuba 3's `direct` integrator (`mitsuba[direct]`, pip `mitsuba`; its
  llvm variant where an LLVM 19+ library is installed, else scalar), on what both compute the same
  way: reflected light only (`--aov reflected` here, `hide_emitters` there) and jittered pixels
  (`film.jitter=true`), the reference of reflected light only. ``peer-tiny``: for the tests.
* ``dynamic``: moving lights (docs/usage.md, "Animated scenes"): `fairground` with
  `scene.animate=true` (20,000 emitters) and `city` with `scene.cars=80` (6,000 emitters and 640
  moving ones), 320x180, 12 frames, 2 seeds, one reference per frame (128 spp, `restir reference
  --frame N`). Each frame's image is its own (nothing accumulates while the lights move): the
  curves are per-frame RMSE and the temporal stability (`temporal_rmse`: the frame-to-frame
  change against the references' change), the bias is that of the last frame's image.
* ``dynamic-tiny``: the same at 64x36 over 3 frames with 16 spp references: for the tests only.

Seeds: the quick preset renders every run with 2 independent seeds, the poster preset with 4
(``--seeds N`` overrides), and frame 1 alone with more (``first_seeds``: quick 16, poster 8, tiny
3, peer 8, peer-tiny 2; ``--first-seeds N`` overrides) for the first-frame comparison, whose
ratios carry a paired bootstrap interval over the seeds (results.py); curves show the seeds'
mean with their min..max band, and the bias table a 95% interval from the seeds' spread and
the reference's own error. The equal-time table gives each method's RMSE after the preset's
wall-clock budgets (quick and tiny: 0.1, 0.5, 2 s and 0.01, 0.05, 0.2 s; poster 1, 5, 20 s),
build times included.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

__all__ = ["Variant", "Preset", "VARIANTS", "BEST_UNBIASED", "display_label", "DYNAMIC_VARIANTS", "PEER_VARIANTS",
           "MITSUBA", "PRESETS", "STUDY_SCENES", "get_preset", "select_variants"]

STUDY_SCENES = ("city", "atrium", "mess", "monkey", "fairground")


@dataclass(frozen=True)
class Variant:
    label: str
    method: str
    sets: tuple[tuple[str, str], ...] = ()

    @property
    def slug(self) -> str:
        return slugify(self.label)


VARIANTS: tuple[Variant, ...] = (
    Variant("uniform", "uniform"),
    Variant("power", "power"),
    Variant("ris", "ris"),
    Variant("restir[biased]", "restir", (("reuse.weights", "biased"),)),
    # Spatial reuse only: no temporal correlation between the accumulated frames.
    Variant("restir[biased,spatial]", "restir", (("reuse.weights", "biased"), ("reuse.temporal", "false"))),
    Variant("restir[unbiased]", "restir", (("reuse.weights", "unbiased"),)),
    Variant("restir-bvh[truncated]", "restir-bvh", (("bvh.mode", "truncated"), ("reuse.weights", "biased"))),
    Variant("restir-bvh[defensive]", "restir-bvh", (("bvh.mode", "defensive"), ("reuse.weights", "unbiased"))),
    # Unbiased candidate sources built on the light tree (docs/results.md), with pairwise reuse.
    Variant("restir[tree]", "restir", (("candidates.source", "tree"), ("reuse.weights", "pairwise"))),
    Variant("restir[grid]", "restir", (("candidates.source", "grid"), ("reuse.weights", "pairwise"))),
    # Defensive with a share that follows how much of the light the boxes hold (bvh.mode=adaptive).
    Variant("restir-bvh[adaptive]", "restir-bvh", (("bvh.mode", "adaptive"), ("reuse.weights", "pairwise"))),
    Variant("restir-bvh[defensive,grid]", "restir-bvh",
            (("bvh.mode", "defensive"), ("bvh.fallback", "grid"), ("reuse.weights", "pairwise"))),
    # The poster's truncated boxes plus 4 BSDF candidates: every emitter a point sees can be drawn,
    # and the reused reservoirs' visibility-aware weights (candidates.bsdf_reuse=shared) keep
    # reuse unbiased; reuse runs pixel by pixel, testing the BSDF support by rays.
    Variant("restir-bvh[truncated+bsdf]", "restir-bvh",
            (("bvh.mode", "truncated"), ("candidates.bsdf", "4"), ("reuse.weights", "pairwise"))),
    # The defensive boxes plus 4 BSDF candidates: full support, so reuse runs in lanes; the
    # reused reservoirs hold the BSDF candidates with visibility-aware weights (unbiased,
    # docs/results.md).
    Variant("restir-bvh[defensive+bsdf]", "restir-bvh",
            (("bvh.mode", "defensive"), ("candidates.bsdf", "4"), ("reuse.weights", "pairwise"))),
    # The same with spatial reuse only: its accumulated frames are independent.
    Variant("restir-bvh[defensive+bsdf,spatial]", "restir-bvh",
            (("bvh.mode", "defensive"), ("candidates.bsdf", "4"), ("reuse.weights", "pairwise"),
             ("reuse.temporal", "false"))),
    # Adaptive boxes (the share follows how much of the light R(x) holds), BSDF candidates,
    # spatial reuse only.
    Variant("restir-bvh[adaptive+bsdf,spatial]", "restir-bvh",
            (("bvh.mode", "adaptive"), ("candidates.bsdf", "4"), ("reuse.weights", "pairwise"),
             ("reuse.temporal", "false"))),
    # The same with the BSDF candidates only where an emitter of R(x) lies within 4 times its
    # radius (candidates.bsdf_near): cheaper frames where emitters are small or far apart (the
    # best unbiased configuration until the thirteenth quick study, docs/results.md).
    Variant("restir-bvh[adaptive+bsdf-near,spatial]", "restir-bvh",
            (("bvh.mode", "adaptive"), ("candidates.bsdf", "4"), ("candidates.bsdf_near", "4"),
             ("reuse.weights", "pairwise"), ("reuse.temporal", "false"))),
    # The same with three spatial passes (reuse.passes=3), each over the last one's reservoirs
    # (Bitterli et al. 2020, section 4): the fallback's candidates spread over more pixels. The
    # best unbiased configuration of the thirteenth quick study (docs/results.md).
    Variant("restir-bvh[adaptive+bsdf-near,spatial x3]", "restir-bvh",
            (("bvh.mode", "adaptive"), ("candidates.bsdf", "4"), ("candidates.bsdf_near", "4"),
             ("reuse.weights", "pairwise"), ("reuse.temporal", "false"), ("reuse.passes", "3"))),
    # The same with stratified candidates (candidates.stratify): each technique's run of light
    # candidates over the strata of its uniform numbers, the BSDF directions over a 2 x 2 grid;
    # the same pmfs. The best unbiased configuration (BEST_UNBIASED, docs/results.md).
    Variant("restir-bvh[adaptive+bsdf-near,spatial x3,stratified]", "restir-bvh",
            (("bvh.mode", "adaptive"), ("candidates.bsdf", "4"), ("candidates.bsdf_near", "4"),
             ("reuse.weights", "pairwise"), ("reuse.temporal", "false"), ("reuse.passes", "3"),
             ("candidates.stratify", "true"))),
    # The same with each pixel's BSDF candidates its own (candidates.bsdf_reuse=own): its
    # neighbours reuse its light-only reservoir.
    Variant("restir-bvh[adaptive+bsdf-near,own,spatial]", "restir-bvh",
            (("bvh.mode", "adaptive"), ("candidates.bsdf", "4"), ("candidates.bsdf_near", "4"),
             ("candidates.bsdf_reuse", "own"), ("reuse.weights", "pairwise"), ("reuse.temporal", "false"))),
)

# The configuration docs/results.md names the best unbiased one; the report and
# scripts/study_table.py mark its rows.
BEST_UNBIASED = "restir-bvh[adaptive+bsdf-near,spatial x3,stratified]"


def display_label(label: str) -> str:
    """A method's label as tables show it: the best unbiased configuration marked."""
    return f"{label} (best unbiased)" if label == BEST_UNBIASED else label


# The peer renderer (python/restir_study/mitsuba_peer.py): Mitsuba 3's direct integrator.
MITSUBA = Variant("mitsuba[direct]", "mitsuba")
PEER_VARIANTS: tuple[Variant, ...] = tuple(v for v in VARIANTS if v.label in (
    "power", "ris", "restir[biased]", "restir[unbiased]", "restir-bvh[truncated]", "restir-bvh[defensive]",
    "restir[tree]", BEST_UNBIASED)) + (MITSUBA,)

# Moving lights: the methods whose light structures follow the emitters (docs/usage.md).
DYNAMIC_VARIANTS: tuple[Variant, ...] = tuple(v for v in VARIANTS if v.label in (
    "power", "ris", "restir[biased]", "restir[unbiased]", "restir-bvh[truncated]", "restir-bvh[defensive]",
    "restir[tree]", BEST_UNBIASED))
DYNAMIC_SCENE_SETS = (("fairground", (("scene.animate", "true"), ("scene.emitters", "20000"))),
                      ("city", (("scene.cars", "80"), ("scene.emitters", "6000"))))


@dataclass(frozen=True)
class Preset:
    name: str
    width: int
    height: int
    frames: int                     # frames per main run (RMSE curve and timing frames)
    bias_frames: int                # frames accumulated by each bias run
    ref_spp: int                    # reference: maximum samples per pixel
    ref_rel_err: float | None       # reference: stop at this relative standard error (None: ref_spp)
    candidates: int = 32            # M
    reuse_k: int = 8
    reuse_radius: float = 5.0
    seed: int = 1                   # the first seed; seed s of `seeds` renders with seed + s
    seeds: int = 1                  # independent seeds per main (and bias) run: curves with bands, bias intervals
    # Seeds of the first-frame comparison: each variant also renders frame 1 alone with the seeds
    # after `seeds`, up to this many in all (0: the main runs' seeds alone). One frame's RMSE
    # varies much from seed to seed (a firefly more or less), and frame 1 is cheap.
    first_seeds: int = 0
    ref_seed: int = 7919            # independent of the method renders
    budgets_s: tuple[float, ...] = (0.1, 0.5, 2.0)  # the equal-time table's wall-clock budgets
    ref_batch: int = 16
    scenes: tuple[str, ...] = STUDY_SCENES
    variants: tuple[Variant, ...] = VARIANTS
    crop: tuple[int, int] = (480, 270)  # size of the image viewer's / crop figure's crop
    extra_sets: tuple[tuple[str, str], ...] = field(default=(("film.jitter", "false"),))
    # Scene keys per scene name (scene.* keys, applied where that scene is in the study).
    scene_sets: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()
    # Moving lights: one reference per frame, per-frame curves and temporal stability.
    dynamic: bool = False
    # What the images hold (`restir --aov`): "full", or "reflected" (no directly seen emission:
    # what the Mitsuba peer renders with hide_emitters).
    aov: str = "full"

    def sets_of_scene(self, scene: str) -> dict:
        return dict(next((sets for name, sets in self.scene_sets if name == scene), ()))

    def method_sets(self) -> tuple[tuple[str, str], ...]:
        """The preset's method parameters (applied where the method knows the key)."""
        return (("candidates.count", str(self.candidates)), ("reuse.k", str(self.reuse_k)),
                ("reuse.radius", fmt_value(self.reuse_radius)))

    def reference_params(self) -> dict:
        return {"spp": self.ref_spp, "rel_err": self.ref_rel_err, "seed": self.ref_seed, "batch": self.ref_batch}


PRESETS: dict[str, Preset] = {
    "poster": Preset("poster", 1920, 1080, frames=20, bias_frames=200, ref_spp=4096, ref_rel_err=0.005,
                     crop=(640, 360), seeds=4, first_seeds=8, budgets_s=(1.0, 5.0, 20.0)),
    # The candidate generators' study (docs/results.md): RMSE over the RGB channels, so every
    # method's target scores the contribution by its norm (target.channels=norm, docs/usage.md).
    "quick": Preset("quick", 480, 270, frames=20, bias_frames=20, ref_spp=256, ref_rel_err=0.01, seeds=2,
                    first_seeds=16, extra_sets=(("film.jitter", "false"), ("target.channels", "norm"))),
    "tiny": Preset("tiny", 64, 36, frames=3, bias_frames=6, ref_spp=32, ref_rel_err=None, crop=(64, 36),
                   first_seeds=3, budgets_s=(0.01, 0.05, 0.2)),
    "peer": Preset("peer", 480, 270, frames=20, bias_frames=20, ref_spp=256, ref_rel_err=0.01, seeds=2,
                   first_seeds=8, variants=PEER_VARIANTS, aov="reflected", extra_sets=(("film.jitter", "true"),)),
    "peer-tiny": Preset("peer-tiny", 64, 36, frames=3, bias_frames=3, ref_spp=32, ref_rel_err=None, crop=(64, 36),
                        first_seeds=2, budgets_s=(0.01, 0.05, 0.2), variants=PEER_VARIANTS, aov="reflected",
                        extra_sets=(("film.jitter", "true"),)),
    "dynamic": Preset("dynamic", 320, 180, frames=12, bias_frames=12, ref_spp=128, ref_rel_err=None, seeds=2,
                      crop=(320, 180), scenes=("fairground", "city"), variants=DYNAMIC_VARIANTS,
                      scene_sets=DYNAMIC_SCENE_SETS, dynamic=True),
    "dynamic-tiny": Preset("dynamic-tiny", 64, 36, frames=3, bias_frames=3, ref_spp=16, ref_rel_err=None, seeds=2,
                           crop=(64, 36), scenes=("fairground", "city"), variants=DYNAMIC_VARIANTS,
                           scene_sets=(("fairground", (("scene.animate", "true"), ("scene.emitters", "2000"))),
                                       ("city", (("scene.cars", "20"), ("scene.emitters", "1000")))),
                           budgets_s=(0.01, 0.05, 0.2), dynamic=True),
}


def get_preset(name: str, scenes=None) -> Preset:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r} (expected one of {', '.join(PRESETS)})")
    p = PRESETS[name]
    if scenes:
        p = replace(p, scenes=tuple(scenes))
    return p


def select_variants(names, variants: tuple[Variant, ...] = VARIANTS) -> tuple[Variant, ...]:
    """Variants of `variants` whose base method or exact label is in `names` (all when `names` is empty)."""
    if not names:
        return variants
    out = []
    known = {v.method for v in variants} | {v.label for v in variants}
    for n in names:
        if n not in known:
            raise ValueError(f"unknown method {n!r} (expected one of {', '.join(sorted(known))})")
    for v in variants:
        if v.method in names or v.label in names:
            out.append(v)
    return tuple(out)


def fmt_value(v) -> str:
    if isinstance(v, float):
        return repr(v).rstrip("0").rstrip(".") if "." in repr(v) else repr(v)
    return str(v)


def slugify(s: str) -> str:
    out = []
    for ch in s:
        if ch.isalnum() or ch in "-_.":
            out.append(ch)
        elif ch in "[]=, ":
            out.append("_")
        else:
            out.append("-")
    return "".join(out).strip("_").replace("__", "_")
