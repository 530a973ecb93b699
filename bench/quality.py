"""The warp's quality on the scene suite, training and held-out side by side (issue 10).

Scenes: `jaxwarp.synthetic.training` (the set bench/tune.py tunes on) and
`jaxwarp.synthetic.held_out` (other seeds, other parameter ranges: never tuned on), 640x480, 48
frames at 24 fps, with their true faces (detector-like boxes, some dropped now and then), masks
and lines. For each set, preset and mode (`full`, and `sequential` with K = 8):

- face error (1 = no correction, 0 = perfect): the mean over scenes and the worst scene, and
  over the whole set the head-frames whose box was dropped against the rest;
- far-line bend p95 (lines more than 2 head radii from every head) and beside-face bend p95
  (the parts from 1.25 to 2 head radii), over all of the set's lines and frames, px;
- wobble p99 over all vertices and frames, px; border, the largest over the set, px.

Then the held-out set rendered at 640x480, 1920x1080 and 3840x2160, and at 640x360 and
1920x1440 to separate the frame's size from its aspect ratio (`full`; the weights are
normalised, so the face error should not change), no faces -> identity in every mode, and the
targets. Writes bench/results/quality.md.

    python -m bench.quality                    # ~30 min on 2 busy cores
    python -m bench.quality --quick            # 2 + 2 scenes x 24 frames, one resolution
    python -m bench.quality --frames 32 --sequential 16 --out bench/results/quality_k16.md
                                               # sequential with a 16-frame lookahead only
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

import jaxwarp
from jaxwarp import synthetic
from jaxwarp.synthetic import held_out, training
from jaxwarp.solve._cache import release_variants
from jaxwarp.synthetic._suite import render_spec

from . import tune_eval as E
from ._common import git_commit

TARGETS = [("face_error", "<=", 0.25), ("face_worst", "<=", 0.30), ("far_bend", "<=", 0.15),
           ("beside_bend", "<=", 1.0), ("wobble", "<=", 0.08), ("border", "<=", 0.005)]
COLUMNS = ("face_error", "face_worst", "face_dropped", "face_present", "far_bend", "beside_bend",
           "wobble", "border")
HEADER = ("| set | preset | mode | face error mean | worst scene | dropped boxes | the rest | "
          "far-line bend p95 px | beside-face bend p95 px | wobble p99 px | border px | s |")


def run_set(scenes, preset: str, mode: str, lookahead: int = 8
            ) -> tuple[dict, list[dict], float]:
    t0 = time.perf_counter()
    results = [E.run(sc, preset=preset, mode=mode, lookahead=lookahead, fast=False)
               for sc in scenes]
    for sc, r in zip(scenes, results):
        r.pop("meshes")
        if not r["converged"]:
            print(f"  {sc.name} {preset} {mode}: not converged (estimated error "
                  f"{r['error_px']:.3g} px)", flush=True)
    return E.pool(results), results, time.perf_counter() - t0


def _row(name, preset, mode, s, seconds):
    vals = " | ".join(f"{s[k]:.3f}" for k in COLUMNS)
    return f"| {name} | {preset} | {mode} | {vals} | {seconds:.0f} |"


def _no_drops(spec):
    return dataclasses.replace(spec, heads=tuple(dataclasses.replace(h, drops=())
                                                 for h in spec.heads))


def identity_check() -> float:
    sc = synthetic.make_scene(160, 120, 8, heads=0, seed=3)
    worst = 0.0
    for mode in jaxwarp.MODES:
        res = jaxwarp.correct_video(sc.frames, sc.focal, faces=sc.faces, masks=sc.masks,
                                    lines=sc.lines, mode=mode, past=2, lookahead=2)
        worst = max(worst, float(np.abs(res.meshes - res.grid).max()))
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--training", type=int, default=None, help="training scenes (default all)")
    ap.add_argument("--held-out", type=int, default=None, help="held-out scenes (default all)")
    ap.add_argument("--no-resolutions", action="store_true")
    ap.add_argument("--sequential", type=int, default=None, metavar="K",
                    help="only sequential mode with this lookahead K, on both sets (no full "
                         "mode, paper preset or frame sizes)")
    ap.add_argument("--only-resolutions", action="store_true",
                    help="only the held-out set at three frame sizes")
    ap.add_argument("--sizes", default="640x480,1920x1080,3840x2160,640x360,1920x1440",
                    help="frame sizes of the held-out set's size check (WxH,...); each is compared "
                         "with the first size and with the first size of its own aspect ratio")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "quality.md"))
    args = ap.parse_args()
    n = args.frames or (24 if args.quick else 48)
    n_tr = args.training or (2 if args.quick else training.COUNT)
    n_ho = args.held_out or (2 if args.quick else held_out.COUNT)
    out = [f"# bench/quality.py" + (" --quick" if args.quick else ""), "",
           f"commit {git_commit()}; load {os.getloadavg()[0]:.1f} at the start. Training scenes "
           f"0-{n_tr - 1} and held-out scenes 0-{n_ho - 1}, 640x480, {n} frames, true faces "
           f"(detector-like boxes), masks and lines.", "", HEADER,
           "|" + "---|" * 13]
    sets = {"training": [training.scene(i, 640, 480, n, pixels=False) for i in range(n_tr)],
            "held-out": [held_out.scene(i, 640, 480, n, pixels=False) for i in range(n_ho)]}
    per_scene = []
    summary = {}
    runs = [] if args.only_resolutions else [("default", "full", 8), ("default", "sequential", 8)]
    if args.sequential:
        runs, args.no_resolutions = [("default", "sequential", args.sequential)], True
    for preset, mode, k in runs:
        label = mode if k == 8 else f"{mode} K = {k}"
        for name, scenes in sets.items():
            s, res, sec = run_set(scenes, preset, mode, k)
            summary[(name, preset, label)] = s
            out.append(_row(name, preset, label, s, sec))
            print(out[-1], flush=True)
            per_scene += [(name, preset, label, sc.name, r) for sc, r in zip(scenes, res)]
    if not args.quick and not args.only_resolutions and not args.sequential:
        s, res, sec = run_set(sets["held-out"], "paper", "full")
        out.append(_row("held-out", "paper", "full", s, sec))
        print(out[-1], flush=True)
        # the same scenes with no box dropped: what filling the gaps of a track could reach
        whole = [render_spec(_no_drops(held_out.spec(i)), 640, 480, n, pixels=False)
                 for i in range(n_ho)]
        s, res, sec = run_set(whole, "default", "full")
        out.append(_row("held-out, no box dropped", "default", "full", s, sec))
        print(out[-1], flush=True)

    out += ["", "Targets (issue 10; held-out set, default preset):", ""]
    shown = (f"sequential K = {args.sequential}" if args.sequential != 8 else "sequential",) \
        if args.sequential else ("full", "sequential")
    for mode in () if args.only_resolutions else shown:
        s = summary[("held-out", "default", mode)]
        parts = []
        for key, op, lim in TARGETS:
            ok = s[key] <= lim
            parts.append(f"{key} {s[key]:.3f} {'<=' if ok else '>'} {lim} "
                         f"({'met' if ok else 'MISSED'})")
        ratio = s["face_dropped"] / s["face_present"]
        parts.append(f"dropped / rest {ratio:.2f} {'<=' if ratio <= 1.2 else '>'} 1.2 "
                     f"({'met' if ratio <= 1.2 else 'MISSED'})")
        out.append(f"- {mode}: " + "; ".join(parts))

    if not args.quick and not args.no_resolutions:
        out += ["", "The held-out set at several frame sizes (`full`, default preset; the same "
                "specs rendered at each size, the mesh 64 cells across the long side; against the "
                "first size, and against the first size of the same aspect ratio, where the heads "
                "sit in the same places):", "",
                "| size | mesh | face error mean | vs first | vs same aspect | worst scene | "
                "far-line bend p95 px | beside-face bend p95 px | wobble p99 px | "
                "CG iterations (scene 0) | s |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        base, by_aspect = None, {}
        for size in args.sizes.split(","):
            w, h = (int(v) for v in size.split("x"))
            scenes = sets["held-out"] if (w, h) == (640, 480) else [
                held_out.scene(i, w, h, n, pixels=False) for i in range(n_ho)]
            s, _, sec = run_set(scenes, "default", "full")
            cfg = E.config(scenes[0])
            iters = E.cg_iterations(cfg, E.frame_datas(cfg, scenes[0]))
            # each size compiles its own solves: let them go, or one process passes the
            # kernel's limit on memory mappings (65530) after a few sizes and LLVM fails
            release_variants()
            base = base or s["face_error"]
            same = by_aspect.setdefault(round(w / h, 3), s["face_error"])
            out.append(f"| {w}x{h} | {cfg.cols}x{cfg.rows} | {s['face_error']:.3f} | "
                       f"{100 * (s['face_error'] / base - 1):+.1f} % | "
                       f"{100 * (s['face_error'] / same - 1):+.1f} % | {s['face_worst']:.3f} | "
                       f"{s['far_bend']:.3f} | {s['beside_bend']:.3f} | {s['wobble']:.3f} | "
                       f"{iters} | {sec:.0f} |")
            print(out[-1], flush=True)

    out += ["", f"No faces -> identity: largest |mesh - grid| over all modes "
                f"{identity_check():.2e} px.", "", "Per scene:", "",
            "| set | preset | mode | scene | face error | dropped | rest | far bend p95 | "
            "beside bend p95 | wobble p99 | border |", "|" + "---|" * 11]
    for name, preset, mode, scene, r in per_scene:
        out.append(f"| {name} | {preset} | {mode} | {scene} | " + " | ".join(
            f"{r[k]:.3f}" for k in ("face_error", "face_error_dropped", "face_error_present",
                                    "line_bend", "beside_bend", "wobble", "border")) + " |")
    out.append(f"\nload at the end {os.getloadavg()[0]:.1f}")
    text = "\n".join(out) + "\n"
    print(text)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
