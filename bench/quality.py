"""The synthetic ground-truth benchmark of the warp (issue: "A synthetic benchmark with ground truth").

Scenes from `jaxwarp.synthetic.make_scene`: 640x480, 105 deg diagonal FOV, 2-4 heads 60-100 px
across (spheres textured with a real face) moving toward the corners over 60 frames, a brick wall
with straight lines; true faces, masks and lines are given. For each preset in `full` mode:
face error (1 = no correction, 0 = perfect), line bend p95 (px, lines farther than 2 head radii
from every head), wobble p99 (px), border (px). Also: no faces -> identity, and the flicker test
(boxes dropped for two frames now and then): face error in the dropped frames, full vs per_frame.

    python -m bench.quality            # 3 scenes x 60 frames
    python -m bench.quality --quick    # 1 scene x 30 frames
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import jaxwarp
from jaxwarp import metrics, synthetic

SCENES = [dict(seed=0, heads=3), dict(seed=1, heads=2), dict(seed=2, heads=4)]
TARGETS = {"face_error": 0.40, "line_bend": 0.3, "wobble": 0.15, "border": 0.5}


def run(scene, **kw):
    t0 = time.perf_counter()
    res = jaxwarp.correct_video(scene.frames, scene.focal, faces=scene.faces, masks=scene.masks,
                                lines=scene.lines, **kw)
    return res, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "quality.md"))
    args = ap.parse_args()
    n = 30 if args.quick else 60
    scenes = SCENES[:1] if args.quick else SCENES
    lines = ["# bench/quality.py" + (" --quick" if args.quick else ""), "",
             f"{len(scenes)} scene(s), {n} frames, 640x480, 105 deg; `full` mode; load "
             f"{os.getloadavg()[0]:.1f}", "",
             "| preset | scene | face error | line bend p95 px | wobble p99 px | border px |",
             "|---|---|---|---|---|---|"]
    summary = {}
    for preset in ("paper", "default"):
        vals = []
        for spec in scenes:
            sc = synthetic.make_scene(n_frames=n, **spec)
            res, _ = run(sc, preset=preset)
            ev = metrics.evaluate(res.meshes, sc)
            v = [ev["face_error"], ev["line_bend"], ev["wobble"], ev["border"]]
            vals.append(v)
            lines.append(f"| {preset} | seed {spec['seed']}, {spec['heads']} heads | "
                         + " | ".join(f"{x:.3f}" for x in v) + " |")
        vals = np.array(vals)
        summary[preset] = vals
        lines.append(f"| **{preset}** | mean / worst | " + " | ".join(
            f"**{m:.3f}** / {w:.3f}" for m, w in zip(vals.mean(0), vals.max(0))) + " |")
    d = summary["default"].max(0)
    lines += ["", "Targets for `default` (worst scene): " + ", ".join(
        f"{k} {d[i]:.3f} {'<=' if d[i] <= t else '>'} {t} ({'met' if d[i] <= t else 'MISSED'})"
        for i, (k, t) in enumerate(TARGETS.items()))]

    # no faces -> identity
    sc0 = synthetic.make_scene(n_frames=8, heads=0, seed=3)
    worst = 0.0
    for mode in jaxwarp.MODES:
        res, _ = run(sc0, mode=mode, past=2, lookahead=2)
        worst = max(worst, float(np.abs(res.meshes - res.grid).max()))
    lines.append(f"No faces -> identity: largest |mesh - grid| over all modes {worst:.2e} px "
                 f"(target <= 0.01).")

    # flicker: boxes dropped for two frames now and then
    scd = synthetic.make_scene(n_frames=n, seed=4, heads=3, drop_boxes=True)
    dropped = np.zeros((n, scd.landmarks.shape[1]), bool)
    for t in range(n):
        present = {f[0] for f in scd.faces[t]}
        dropped[t] = [scd.visible[t, k] and k not in present for k in range(dropped.shape[1])]
    rows = []
    for mode in ("full", "per_frame"):
        res, _ = run(scd, mode=mode)
        fe = metrics.face_error(res.meshes, 480, 640, scd.landmarks, scd.stereo_landmarks,
                                scd.head_radius, scd.visible)
        w, p = fe["warped"], fe["perspective"]
        ratio = lambda sel: float(np.nansum(w[sel]) / np.nansum(p[sel]))  # noqa: E731
        rows.append((mode, ratio(dropped), ratio(~dropped & scd.visible)))
    lines.append("")
    lines.append("Dropped boxes (two frames now and then): face error of a head in the frames where "
                 "its box is missing, against the frames where it is present:")
    lines.append("")
    lines.append("| mode | face error, box dropped | face error, box present |")
    lines.append("|---|---|---|")
    for mode, a, b in rows:
        lines.append(f"| {mode} | {a:.3f} | {b:.3f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
