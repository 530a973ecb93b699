"""End to end with perception on the held-out set: `correct_video(frames, focal)` with nothing else
given (faces, masks and lines detected), against the same call given the scene's true faces,
masks and lines (issue 10: at least 90 % of the true-input improvement of the face error, and
far-line bend p95 <= 0.2 px).

    python -m bench.end_to_end                 # held-out scenes 0-7, 640x480, 48 frames
    python -m bench.end_to_end --scenes 2 --frames 24
    python -m bench.end_to_end --set training   # the set to tune perception on
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import jaxwarp
from jaxwarp.synthetic import held_out, training

from . import tune_eval as E
from ._common import git_commit


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--set", choices=("held-out", "training"), default="held-out",
                    help="the scene set (tune the perception on training, report held-out)")
    ap.add_argument("--scenes", type=int, default=None, help="the first N scenes (all)")
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--mode", default="full")
    ap.add_argument("--out", default=None, help="(bench/results/end_to_end.md, or "
                    "end_to_end_training.md for the training set)")
    args = ap.parse_args()
    suite = held_out if args.set == "held-out" else training
    scenes = suite.COUNT if args.scenes is None else args.scenes
    if args.out is None:
        name = "end_to_end.md" if args.set == "held-out" else "end_to_end_training.md"
        args.out = os.path.join(os.path.dirname(__file__), "results", name)
    out = [f"# bench/end_to_end.py --set {args.set} --scenes {scenes} --frames {args.frames} --mode "
           f"{args.mode}", "", f"commit {git_commit()}; load {os.getloadavg()[0]:.1f} at the start; "
           f"{args.set} scenes, 640x480, default preset.", "",
           "| scene | input | face error | far-line bend p95 px | beside-face bend p95 px | "
           "wobble p99 px | border px | wall s |", "|---|---|---|---|---|---|---|---|"]
    given, auto = [], []
    for i in range(scenes):
        sc = suite.scene(i, 640, 480, args.frames)
        for name, kw, bucket in (("true", dict(faces=sc.faces, masks=sc.masks, lines=sc.lines),
                                  given), ("detected", {}, auto)):
            t0 = time.perf_counter()
            res = jaxwarp.correct_video(sc.frames, sc.focal, mode=args.mode, **kw)
            dt = time.perf_counter() - t0
            r = E.score(sc, res.meshes)
            bucket.append(r)
            out.append(f"| {sc.name} | {name} | {r['face_error']:.3f} | {r['line_bend']:.3f} | "
                       f"{r['beside_bend']:.3f} | {r['wobble']:.3f} | {r['border']:.3f} | "
                       f"{dt:.1f} |")
            print(out[-1], flush=True)
    g, a = E.pool(given), E.pool(auto)
    frac = (1 - a["face_error"]) / (1 - g["face_error"])
    per = [(1 - x["face_error"]) / (1 - y["face_error"]) for x, y in zip(auto, given)]
    out += ["", "| input | face error mean | worst | far-line bend p95 px | beside-face bend p95 "
            "px | wobble p99 px | border px |", "|---|---|---|---|---|---|---|"]
    for name, s in (("true faces, masks, lines", g), ("detected (nothing given)", a)):
        out.append(f"| {name} | {s['face_error']:.3f} | {s['face_worst']:.3f} | "
                   f"{s['far_bend']:.3f} | {s['beside_bend']:.3f} | {s['wobble']:.3f} | "
                   f"{s['border']:.3f} |")
    out += ["", f"Improvement with detection: {100 * frac:.1f} % of the improvement with the true "
                f"inputs (target >= 90 %; per scene {', '.join(f'{100 * p:.0f}' for p in per)} %). "
                f"Far-line bend p95 with detection {a['far_bend']:.3f} px (target <= 0.2).",
            f"\nload at the end {os.getloadavg()[0]:.1f}"]
    text = "\n".join(out) + "\n"
    print(text)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text)
    return np.array(per)


if __name__ == "__main__":
    main()
