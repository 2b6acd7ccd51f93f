"""One self-contained report.html: every image is a base64 data URI, no external URL, no library.

Numbers in the tables come from the run and reference JSONs (via results.summary); the bias
column is computed from the EXR images (results.relative_bias). The page's own vanilla JS
flips between the methods and the reference (click the image, or the buttons; shift-click goes
back), zooms with the wheel or the +/- buttons (a CSS transform about the cursor), and checks
itself on load: it sets data-images (count), data-bad-images and data-ok="1" on <body> when
every <img> decoded (naturalWidth > 0) and no error was caught (window.onerror,
unhandledrejection and console.error go into <html data-errors>).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import time
from pathlib import Path

from .plots import crop_box, crop_png
from .presets import BEST_UNBIASED, display_label
from .results import SceneResult, first_frame_rows, first_frame_scenes

__all__ = ["write_report"]

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:1.5em auto;max-width:1500px;color:#222;padding:0 1em}
h1{margin-bottom:.2em} h2{border-bottom:2px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0;font-size:13px}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:right} th{background:#f0f0f0}
td.l,th.l{text-align:left} .muted{color:#777;font-size:12px}
.figs{display:flex;flex-wrap:wrap;gap:10px} .figs img{max-width:100%;border:1px solid #ddd}
figure{margin:0} figcaption{font-size:12px;color:#555;max-width:720px}
.viewer{margin:.8em 0;border:1px solid #bbb;padding:8px;display:inline-block;background:#fafafa}
.viewer .controls{margin-bottom:6px;font-size:13px;display:flex;flex-wrap:wrap;gap:6px;align-items:center}
.viewer button{font-size:12px;padding:2px 7px;cursor:pointer;border:1px solid #999;background:#fff;border-radius:3px}
.viewer button.on{background:#333;color:#fff}
.stage{position:relative;overflow:hidden;background:#000;cursor:pointer}
.pan{position:absolute;left:0;top:0;transform-origin:0 0}
.pan img{position:absolute;left:0;top:0;display:none;image-rendering:pixelated}
.pan img.show{display:block}
.caption{font-weight:600;margin-left:8px}
code{background:#f3f3f3;padding:0 3px}
"""

JS_HEAD = """
(function(){
  var root=document.documentElement;
  function rec(m){root.setAttribute('data-errors',(root.getAttribute('data-errors')||'')+String(m)+';');}
  window.onerror=function(msg,src,line,col){rec(msg+' @'+line+':'+col);return false;};
  window.addEventListener('unhandledrejection',function(e){rec('unhandled rejection: '+e.reason);});
  var ce=console.error;console.error=function(){rec(Array.prototype.join.call(arguments,' '));return ce.apply(console,arguments);};
})();
"""

JS_BODY = """
(function(){
  function setupViewer(v){
    var stage=v.querySelector('.stage'),pan=v.querySelector('.pan');
    var imgs=Array.prototype.slice.call(pan.querySelectorAll('img'));
    var mbtns=Array.prototype.slice.call(v.querySelectorAll('button[data-idx]'));
    var fbtns=Array.prototype.slice.call(v.querySelectorAll('button[data-frame]'));
    var cap=v.querySelector('.caption');
    var n=mbtns.length,idx=0,frame='first',s=1,tx=0,ty=0;
    function show(){
      imgs.forEach(function(im){
        var f=im.getAttribute('data-frame');
        var on=(+im.getAttribute('data-idx')===idx)&&(f==='both'||f===frame);
        im.classList.toggle('show',on); if(on){cap.textContent=im.getAttribute('alt');}
      });
      mbtns.forEach(function(b){b.classList.toggle('on',+b.getAttribute('data-idx')===idx);});
      fbtns.forEach(function(b){b.classList.toggle('on',b.getAttribute('data-frame')===frame);});
    }
    function apply(){pan.style.transform='translate('+tx+'px,'+ty+'px) scale('+s+')';}
    function zoomAt(f,cx,cy){var ns=Math.min(32,Math.max(1,s*f));tx=cx-(cx-tx)*ns/s;ty=cy-(cy-ty)*ns/s;s=ns;
      if(s===1){tx=0;ty=0;} apply();}
    mbtns.forEach(function(b){b.addEventListener('click',function(){idx=+b.getAttribute('data-idx');show();});});
    fbtns.forEach(function(b){b.addEventListener('click',function(){frame=b.getAttribute('data-frame');show();});});
    stage.addEventListener('click',function(e){idx=(idx+(e.shiftKey?n-1:1))%n;show();});
    stage.addEventListener('wheel',function(e){e.preventDefault();var r=stage.getBoundingClientRect();
      zoomAt(e.deltaY<0?1.25:0.8,e.clientX-r.left,e.clientY-r.top);},{passive:false});
    v.querySelector('[data-zoom=in]').addEventListener('click',function(){zoomAt(1.5,stage.clientWidth/2,stage.clientHeight/2);});
    v.querySelector('[data-zoom=out]').addEventListener('click',function(){zoomAt(1/1.5,stage.clientWidth/2,stage.clientHeight/2);});
    v.querySelector('[data-zoom=reset]').addEventListener('click',function(){s=1;tx=0;ty=0;apply();});
    show();apply();
  }
  Array.prototype.forEach.call(document.querySelectorAll('.viewer'),setupViewer);
  window.addEventListener('load',function(){
    var imgs=Array.prototype.slice.call(document.images),bad=[];
    imgs.forEach(function(im){if(!(im.complete&&im.naturalWidth>0)){bad.push(im.getAttribute('alt')||'?');}});
    var b=document.body;
    b.setAttribute('data-images',String(imgs.length));
    b.setAttribute('data-bad-images',bad.join('|'));
    b.setAttribute('data-ok',(bad.length===0&&!document.documentElement.getAttribute('data-errors'))?'1':'0');
    if(location.hash==='#selftest'){selftest(b);}
  });
  // #selftest: click every viewer once and zoom it once, and record whether the shown image and
  // the transform changed (for the headless browser test).
  function selftest(b){
    var res=[];
    Array.prototype.forEach.call(document.querySelectorAll('.viewer'),function(v){
      var shown=function(){var s=v.querySelector('.pan img.show');return s?s.getAttribute('alt'):'';};
      var a=shown();v.querySelector('.stage').dispatchEvent(new MouseEvent('click',{bubbles:true}));
      var flipped=shown()!==a&&shown()!=='';
      var pan=v.querySelector('.pan'),t0=pan.style.transform;
      v.querySelector('.stage').dispatchEvent(new WheelEvent('wheel',{deltaY:-100,clientX:10,clientY:10,bubbles:true,cancelable:true}));
      var zoomed=pan.style.transform!==t0;
      res.push((flipped?'1':'0')+(zoomed?'1':'0'));
    });
    b.setAttribute('data-selftest',res.join(','));
  }
})();
"""


# Image previews in the page (the full-resolution EXR files are linked beside them): renders
# and references as JPEG at this quality, figures as 256-colour PNG (plots have few colours).
JPEG_QUALITY = 82


def _uri_file(path: Path) -> str:
    """A figure as a data URI: its PNG reduced to a 256-colour palette."""
    from PIL import Image

    buf = io.BytesIO()
    with Image.open(path) as im:
        im.convert("RGB").quantize(256).save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _uri_image(im) -> str:
    """A render's or reference's preview as a JPEG data URI."""
    buf = io.BytesIO()
    im.convert("RGB").save(buf, format="JPEG", quality=JPEG_QUALITY)
    return "data:image/jpeg;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _method(label: str) -> str:
    """A table's method cell: the label, the best unbiased configuration marked (presets.display_label)."""
    return html.escape(display_label(label))


def _exr_link(path: Path, report_dir: Path, label: str) -> str:
    """A relative link to a full-resolution EXR (it opens with the files beside the report)."""
    rel = os.path.relpath(Path(path).with_suffix(".exr"), report_dir)
    return f"<a href='{html.escape(rel)}'>{html.escape(label)}</a>"


def fmt(x, digits: int = 4) -> str:
    if x is None:
        return "–"
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, int):
        return f"{x:,}"
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return html.escape(str(x))
    if math.isnan(xf):
        return "–"
    if xf == 0:
        return "0"
    if abs(xf) >= 1e5 or abs(xf) < 1e-3:
        return f"{xf:.{digits - 1}e}"
    return f"{xf:.{digits}g}"


def _table(headers, rows, left=1) -> str:
    h = "".join(f"<th class='l'>{html.escape(c)}</th>" if i < left else f"<th>{html.escape(c)}</th>"
                for i, c in enumerate(headers))
    body = []
    for r in rows:
        body.append("<tr>" + "".join(f"<td class='l'>{c}</td>" if i < left else f"<td>{c}</td>"
                                     for i, c in enumerate(r)) + "</tr>")
    return f"<table><tr>{h}</tr>{''.join(body)}</table>"


def _viewer(sr: SceneResult, crop, last_frame: int, report_dir: Path) -> str:
    ref_png = sr.ref_path.with_suffix(".png")
    with open(ref_png, "rb") as f:
        from PIL import Image
        im = Image.open(f)
        w, h = im.size
    box = crop_box(w, h, crop)
    cw, ch = box[2] - box[0], box[3] - box[1]
    up = max(1, 480 // cw)          # small crops are shown enlarged (pixelated)
    imgs, btns = [], []
    entries = [("reference", None)] + [(rr.label, rr) for rr in sr.main]
    for i, (label, rr) in enumerate(entries):
        btns.append(f"<button data-idx='{i}'>{html.escape(label)}</button>")
        if rr is None:
            spp = sr.ref_json.get("spp")
            alt = f"reference ({spp} spp)"
            imgs.append(f"<img data-idx='{i}' data-frame='both' width='{cw * up}' height='{ch * up}' alt='{html.escape(alt)}' "
                        f"src='{_uri_image(crop_png(ref_png, box))}'>")
            continue
        for frame, path, rm in (("first", rr.run.frame_path(1, ".png"), rr.rmse_at(1)),
                                ("final", rr.run.out.with_suffix(".png"), rr.json.get("rmse"))):
            n = 1 if frame == "first" else last_frame
            alt = f"{label}, frame {n}, RMSE {fmt(rm)}"
            imgs.append(f"<img data-idx='{i}' data-frame='{frame}' width='{cw * up}' height='{ch * up}' "
                        f"alt='{html.escape(alt)}' src='{_uri_image(crop_png(path, box))}'>")
    crop_note = f"crop x {box[0]}..{box[2]}, y {box[1]}..{box[3]} of {w}x{h}" if (cw, ch) != (w, h) else f"{w}x{h}"
    links = [_exr_link(sr.ref_path, report_dir, "reference")]
    for rr in sr.main:
        links.append(f"{html.escape(rr.label)} ({_exr_link(rr.run.frame_path(1), report_dir, 'frame 1')}, "
                     f"{_exr_link(rr.run.out, report_dir, f'frame {last_frame}')})")
    return (f"<div class='viewer'><div class='controls'>frame <button data-frame='first'>1</button>"
            f"<button data-frame='final'>{last_frame}</button> | {''.join(btns)} | zoom "
            f"<button data-zoom='in'>+</button><button data-zoom='out'>&minus;</button>"
            f"<button data-zoom='reset'>1:1</button><span class='caption'></span></div>"
            f"<div class='stage' style='width:{cw * up}px;height:{ch * up}px'><div class='pan'>{''.join(imgs)}</div></div>"
            f"<div class='muted'>{crop_note}; click the image for the next method (shift-click: previous), "
            f"wheel to zoom about the cursor; images are JPEG previews of the renderer's PNGs.</div>"
            f"<div class='muted exr'>Full-resolution EXR: {'; '.join(links)}</div></div>")


def _fig(fig: dict, caption: str) -> str:
    return (f"<figure><img src='{_uri_file(fig['png'])}' alt='{html.escape(fig['name'])}'>"
            f"<figcaption>{html.escape(caption)} (<code>figures/{html.escape(fig['svg'].name)}</code>)"
            f"</figcaption></figure>")


CAPTIONS = {
    "rmse_frames": "RMSE of the accumulated image against the reference after each frame (renderer JSON rmse); "
                   "dashed: the reference's noise floor sqrt(mean REF.var).",
    "frame_time": "Median time per stage over the run's frames, stacked; whiskers: min..max of the frame time.",
    "crops": "First frame of every method beside the reference; bottom row: |img - ref| / mean(ref) (log scale).",
    "rmse_time": "RMSE against wall-clock: timings_ms.build + bvh_build_ms + tree_build_ms + emitter_tracer_build_ms + cumulative frame ms.",
    "relmse_frames": "relMSE = mean (img - ref)^2 / (ref^2 + 0.01) after each frame (renderer JSON relmse), the "
                     "seeds' mean with their min..max band.",
    "flip": "Mean HDR-FLIP (flip-evaluator, ACES tone map, 67 pixels per degree) of frame 1 and of the last frame, "
            "the first seed's images.",
    "temporal": "Temporal stability: RMSE of (this frame - the last) - (its reference - the last one's), per frame: "
                "flicker beyond what the true image does as the lights move.",
}


def write_report(path: Path, summary: dict, scenes: list[SceneResult], figures: dict, preset, stats: dict,
                 commands_file: Path | None = None) -> Path:
    path = Path(path)
    last = preset.frames
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>ReSTIR Lab study: {preset.name}"
             f"</title><script>{JS_HEAD}</script><style>{CSS}</style></head><body>"]
    parts.append(f"<h1>ReSTIR Lab study &mdash; preset <code>{html.escape(preset.name)}</code></h1>")
    parts.append(f"<p class='muted'>Generated {time.strftime('%Y-%m-%d %H:%M:%S')} by restir-study from the run JSONs in "
                 f"<code>{html.escape(str(path.parent))}</code>; binary <code>{html.escape(summary['binary'])}</code>."
                 f"</p>")
    scene_names = ", ".join(s.label for s in scenes)
    methods = ", ".join(dict.fromkeys(rr.label for s in scenes for rr in s.main))
    parts.append(_table(["setting", "value"], [
        ["resolution", f"{preset.width} x {preset.height}"],
        ["frames per run (RMSE curve, timing frames)", str(preset.frames)],
        ["seeds", ", ".join(str(x) for x in summary.get("seeds", [preset.seed]))],
        ["bias accumulation frames", str(preset.bias_frames) + (" (the main runs)" if preset.bias_frames <= preset.frames else "")],
        ["M candidates / k neighbours / radius", f"{preset.candidates} / {preset.reuse_k} / {fmt(preset.reuse_radius)} px"],
        ["reference", f"restir reference, max {preset.ref_spp} spp" +
         (f", --rel-err {preset.ref_rel_err}" if preset.ref_rel_err else "") + f", seed {preset.ref_seed}"],
        *[[k, html.escape(v) + (" (pixel centres)" if (k, v) == ("film.jitter", "false") else "") +
           " for every render" + (" and reference" if k == "film.jitter" else "")] for k, v in preset.extra_sets],
        ["scenes", html.escape(scene_names)], ["methods", html.escape(methods)],
        ["timings", "wall-clock ms from the run JSONs, measured while the renderer used all cores; other load on the "
                    "machine at the time inflates them (compare min..max)"],
        ["renders this invocation", f"{stats.get('rendered', '?')} rendered, {stats.get('skipped', '?')} skipped (complete)"],
    ]))
    # Equal time first: what a user would get from each method for the same wall-clock.
    labels = list(dict.fromkeys(rr.label for s in scenes for rr in s.main))
    n_seeds = len(summary.get("seeds", [1]))
    seeds_note = f"the mean of {n_seeds} seeds" if n_seeds > 1 else "one seed"
    if preset.dynamic:
        # Moving lights: each frame's image is its own; the error per frame and the flicker.
        parts.append("<h2 id='moving'>Moving lights: error per frame and temporal stability</h2><p>The lights (and "
                     "the meshes that carry them) move every frame; each frame is measured against the reference of "
                     f"its own pose ({seeds_note}). <i>RMSE per frame</i>: the mean over the frames of each frame's "
                     "RMSE; <i>temporal RMSE</i>: the mean over frames 2.. of the RMSE of (frame - last frame) - "
                     "(reference - last reference); <i>update ms</i>: the median time to move the scene and the "
                     "light structures (<code>stages.update</code>), included in the frame time. <b>Bold</b>: the "
                     "lowest of the column.</p>")
        cols = [("rmse_per_frame_mean", "RMSE per frame"), ("temporal_rmse_mean", "temporal RMSE"),
                ("median_frame_ms", "median ms/frame"), ("median_update_ms", "update ms"),
                ("light_update_ms", "light structure ms")]
        for s in summary["scenes"]:
            best = {k: min((r[k] for r in s["runs"] if r.get(k) is not None), default=None) for k, _ in cols[:3]}
            rows = [[_method(r["label"])] + [("–" if r.get(k) is None else
                                                  (f"<b>{fmt(r[k])}</b>" if best.get(k) == r[k] else fmt(r[k])))
                                                 for k, _ in cols] for r in s["runs"]]
            parts.append(f"<h3>{html.escape(s['scene'])}</h3>")
            parts.append(_table(["method"] + [c for _, c in cols], rows))
    parts.append("<h2 id='equal-time'>Equal time: RMSE after a wall-clock budget</h2><p>Each method's RMSE after "
                 "the last frame it finishes within the budget on this machine, scene and light-structure builds "
                 f"included ({seeds_note}); when each frame finishes comes from the method's median set-up, first "
                 "frame and later frame over all its runs, so that a burst of load on a shared machine during one "
                 "run moves the verdict little (each run's own clock: <code>equal_time_measured</code> in "
                 "summary.json, the RMSE-against-time figure); <b>bold</b>: the lowest of the column; &ndash;: not "
                 "even one frame within the budget." + (" With moving lights that is the error of the frame on screen at that "
                 "time, not of an accumulation." if preset.dynamic else "") + "</p>")
    budgets = [f"{t:g} s" for t in summary.get("budgets_s", [])]
    for s in summary["scenes"]:
        rows = []
        best = {b: min((r["equal_time"].get(b) for r in s["runs"] if r["equal_time"].get(b) is not None),
                       default=None) for b in budgets}
        for r in s["runs"]:
            row = [_method(r["label"])]
            for b in budgets:
                v = r["equal_time"].get(b)
                row.append("–" if v is None else (f"<b>{fmt(v)}</b>" if v == best[b] else fmt(v)))
            rows.append(row)
        parts.append(f"<h3>{html.escape(s['scene'])}</h3>")
        parts.append(_table(["method"] + budgets, rows))
    # The first frame over more seeds, with intervals.
    n_first = len(summary.get("first_seeds", []))
    if first_frame_scenes(summary):
        parts.append(f"<h2 id='first-frame'>First frame over {n_first} seeds</h2><p>One frame's RMSE varies much "
                     "from seed to seed, so every method also renders frame 1 alone with the seeds after the main "
                     f"runs' ({n_first} in all): the seeds' mean RMSE with a 95% interval, and the best unbiased "
                     f"configuration's ({html.escape(BEST_UNBIASED)}) mean over the method's, with a 95% interval "
                     "from a paired bootstrap over the seeds (a ratio below 1: the best unbiased configuration's "
                     "first frame is better). The median and the worst seed show the tail: a method whose worst seed "
                     "lies far above its median makes rare large fireflies, whose share of the mean a few seeds "
                     "see only by chance (the interval cannot show what no seed drew).</p>")
        for s in first_frame_scenes(summary):
            rows = [[_method(label), *cells] for label, *cells in first_frame_rows(s)]
            if rows:
                parts.append(f"<h3>{html.escape(s['scene'])}</h3>")
                if s["first_frame"]["best_unbiased"]:
                    parts.append(_table(["method", "RMSE frame 1 [95%]", "median", "worst seed",
                                         "best unbiased / method [95%]"], rows))
                else:  # the best unbiased configuration is not among the methods
                    parts.append(_table(["method", "RMSE frame 1 [95%]", "median", "worst seed"],
                                        [row[:4] for row in rows]))
    # Overview tables across scenes.
    parts.append("<h2>Summary: error at the last frame</h2><p>RMSE, relMSE = mean (img - ref)^2 / (ref^2 + 0.01), "
                 f"and mean HDR-FLIP (ACES tone map, 67 pixels per degree; the first seed's images) after {last} "
                 f"frames; RMSE and relMSE are {seeds_note}.</p>")
    rows = []
    for lab in labels:
        row = [_method(lab)]
        for s in summary["scenes"]:
            r = next((x for x in s["runs"] if x["label"] == lab), None)
            row.append(" / ".join(fmt(r[k], 3) for k in ("rmse_final_mean", "relmse_final_mean", "flip_final"))
                       if r else "–")
        rows.append(row)
    parts.append(_table(["method (RMSE / relMSE / FLIP)"] + [s["scene"] for s in summary["scenes"]], rows))
    parts.append("<h2>Bias</h2><p>Relative error of the accumulated image, sum(img - ref) / sum(ref), after "
                 f"{preset.bias_frames} frames (computed from the EXR images), the mean of {seeds_note} with a 95% "
                 "interval from the seeds' spread (Student t) and the reference's own error; <b>biased</b> where the "
                 "interval excludes zero. <i>ref s.e.</i>: the reference's own standard error of that ratio, "
                 "sqrt(sum REF.var) / sum(ref)." + (" With one seed the method's own noise is not in the interval: "
                 "render with --seeds 2 or more to tell bias from noise." if n_seeds == 1 else "") + "</p>")
    rows = []
    for lab in [v.label for v in preset.variants if any(v.label in s["bias"] for s in summary["scenes"])]:
        row = [_method(lab)]
        for s in summary["scenes"]:
            b = s["bias"].get(lab)
            if not b:
                row.append("–")
                continue
            cell = f"{fmt(100 * b['rel_bias'], 3)} ± {fmt(100 * b['half_width'], 2)} %"
            row.append(f"<b>{cell} biased</b>" if b.get("biased") else cell)
        rows.append(row)
    ref_row = ["ref s.e."] + [f"{fmt(100 * s['bias'][next(iter(s['bias']))]['ref_err'], 3)} %"
                              if s["bias"] and next(iter(s["bias"].values()))["ref_err"] is not None else "–"
                              for s in summary["scenes"]]
    parts.append(_table(["method"] + [s["scene"] for s in summary["scenes"]], rows + [ref_row]))
    # BVH.
    if figures.get("global"):
        parts.append("<h2>Light BVH build and sweeps</h2><div class='figs'>")
        for f in figures["global"]:
            cap = ("Light BVH build time (bvh_build_ms of one-frame restir-bvh[truncated] runs), simple vs visibility "
                   "influence boxes; hatched: the influence-box part (bvh_boxes_ms).") if f["name"] == "bvh_build" else \
                  f"RMSE at frame 1 (dashed) and frame {last} (solid) against the swept value."
            parts.append(_fig(f, cap))
        parts.append("</div>")
        rows = []
        for s in summary["scenes"]:
            for boxes, b in s["bvh"].items():
                rows.append([html.escape(s["scene"]), boxes, fmt(b["bvh_build_ms"]), fmt(b["bvh_boxes_ms"]),
                             fmt(b["relevant_mean"]), fmt(b["rmse_first"])])
        if rows:
            parts.append(_table(["scene", "boxes", "bvh_build_ms", "bvh_boxes_ms", "relevant_mean", "RMSE frame 1"],
                                rows, left=2))
    # Per scene.
    for sr, s in zip(scenes, summary["scenes"]):
        parts.append(f"<h2 id='scene-{html.escape(sr.inst.slug)}'>Scene {html.escape(sr.label)}</h2>")
        ref = s["reference"]
        parts.append(f"<p class='muted'>scene hash {html.escape(str(s['hash']))}; reference {fmt(ref['spp'])} spp, "
                     f"relative standard error {fmt(ref['rel_err'])}, {fmt((ref['render_ms'] or 0) / 1000)} s, "
                     f"noise floor {fmt(ref['noise_floor'])}; cache <code>{html.escape(sr.inst.ref_key)}</code></p>")
        parts.append(_viewer(sr, preset.crop, last, path.parent))
        rows = []
        for r in s["runs"]:
            rows.append([_method(r["label"]), fmt(r["rmse_first_mean"]), fmt(r["rmse_final_mean"]),
                         fmt(r["relmse_final_mean"]), fmt(r["flip_first"]), fmt(r["flip_final"]), fmt(r["median_frame_ms"]),
                         f"{fmt(r['min_frame_ms'])}..{fmt(r['max_frame_ms'])}", fmt(r["build_ms"]),
                         fmt(r["bvh_build_ms"]), fmt(r["relevant_mean"]), fmt(r["relevant_max"]),
                         fmt(r["relevant_empty_fraction"]), fmt(r["nan_count"])])
        parts.append(_table(["method", "RMSE f1", f"RMSE f{last}", f"relMSE f{last}", "FLIP f1", f"FLIP f{last}",
                             "median ms/frame", "min..max ms", "build ms",
                             "bvh_build_ms", "relevant mean", "relevant max", "relevant empty", "NaN px"], rows))
        parts.append("<div class='figs'>")
        for f in figures["scenes"].get(sr.label, []):
            kind = next((k for k in CAPTIONS if f["name"].startswith(k)), "")
            parts.append(_fig(f, CAPTIONS.get(kind, "")))
        parts.append("</div>")
    if commands_file and Path(commands_file).is_file():
        n = sum(1 for line in Path(commands_file).read_text().splitlines() if line and not line.startswith("#"))
        parts.append(f"<p class='muted'>{n} commands in <code>commands.txt</code> (all invocations).</p>")
    parts.append(f"<script>{JS_BODY}</script></body></html>")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(parts), encoding="utf-8")
    tmp.replace(path)
    return path
