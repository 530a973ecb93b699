"""Merged, tracked lines against fragments and the true lines: line bend and the cost of merging.

On synthetic scenes (`jaxwarp.synthetic.make_scene`: a brick wall of long straight lines, heads
moving toward the corners) `jaxwarp.correct_video` runs in `full` mode with the true faces and
masks and three sets of lines:

- `true`: the scene's visible wall segments (the ground truth);
- `fragments`: `perception.LineTracker(merge=False)`, the tracker as it was before merging (LSD
  fragments tracked one by one);
- `merged`: `perception.LineTracker()` (collinear fragments merged into one line each).

Both trackers see the frames and the face regions that `correct_video` would use (the enlarged
face boxes intersected with the masks). For each it reports line bend p95 and max (px,
`jaxwarp.metrics.line_bend`: wall lines farther than 2 head radii from every head), face error
and wobble p99, at the preset's lambda_l and at other `--line` values. The cost: the tracker's
ms per frame with and without merging (the least over `--repeat` identical runs, per frame), and
the merging step alone (`LineTracker.merge_ms`).

    python -m bench.lines                                   # 640x480 and 1024x768, seeds 0-2
    python -m bench.lines --sizes 640x480 --seeds 0 --frames 20 --line 2048
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

import jaxwarp
from jaxwarp import metrics, synthetic
from jaxwarp._config import make_config
from jaxwarp.perception import LineTracker, face_region
from jaxwarp.perception._frames import FlowFrame

from bench._common import git_commit

TARGET = 0.05  # px: merged lines' bend p95 at most this far above the true lines'


def _value(text: str):
    text = text.strip()
    if text in ("True", "False", "None"):
        return {"True": True, "False": False, "None": None}[text]
    try:
        return int(text)
    except ValueError:
        return float(text)


def _kwargs(text: str) -> dict:
    """'a=1,b=2.5' -> {'a': 1, 'b': 2.5} (numbers and True/False/None)."""
    pairs = (item.split("=") for item in filter(None, (t.strip() for t in text.split(","))))
    return {k.strip(): _value(v) for k, v in pairs}


def track(scene, regions, repeat: int, **options) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Run a LineTracker over the scene: its lines per frame, ms per frame and merge ms per frame
    (each the least over ``repeat`` identical runs)."""
    flows = [FlowFrame.from_rgb(f) for f in scene.frames]
    best = np.full(len(flows), np.inf)
    merge = np.full(len(flows), np.inf)
    for _ in range(max(1, repeat)):
        lt = LineTracker(**options)
        lines = []
        for n, (flow, region) in enumerate(zip(flows, regions)):
            t = time.perf_counter()
            lines.append(lt._update(flow, region))
            best[n] = min(best[n], (time.perf_counter() - t) * 1e3)
            merge[n] = min(merge[n], lt.merge_ms)
    return lines, best, merge


def describe(lines: list[np.ndarray]) -> dict:
    seg = np.concatenate([np.asarray(x).reshape(-1, 4) for x in lines])
    length = np.sort(np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]))
    # the length-weighted median: half of all line length lies in segments at least this long
    half = np.searchsorted(np.cumsum(length), 0.5 * length.sum()) if len(seg) else 0
    return {"segments": len(seg) / len(lines), "median_length": float(length[half]) if len(seg) else 0.0,
            "length": float(length.sum()) / len(lines)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="640x480,1024x768")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--heads", type=int, default=3)
    ap.add_argument("--line", default="2048,512,8192", help="lambda_l values (the first is reported as the main one)")
    ap.add_argument("--repeat", type=int, default=3, help="tracker runs per scene for the timings")
    ap.add_argument("--tracker", default="", help="options of the merging tracker, e.g. 'max_lines=450'")
    ap.add_argument("--cost-only", action="store_true", help="only time the trackers (no solves)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "lines.md"))
    args = ap.parse_args()
    weights = [float(v) for v in args.line.split(",")]
    seeds = [int(v) for v in args.seeds.split(",")]
    options = _kwargs(args.tracker)
    load0, commit = os.getloadavg()[0], git_commit()
    rows, cost, summary = [], [], {}
    for size in args.sizes.split(","):
        width, height = (int(v) for v in size.lower().split("x"))
        cfg = make_config("default", height=height, width=width)
        for seed in seeds:
            sc = synthetic.make_scene(width, height, n_frames=args.frames, seed=seed, heads=args.heads)
            regions = [face_region(sc.faces[n], sc.masks[n], cfg.face_expand) for n in range(sc.n_frames)]
            frag, frag_ms, _ = track(sc, regions, args.repeat, merge=False)
            merged, merged_ms, merge_ms = track(sc, regions, args.repeat, **options)
            cost.append((size, seed, float(frag_ms.mean()), float(merged_ms.mean()), float(merge_ms.mean()),
                         describe(frag), describe(merged)))
            sets = {"true": sc.lines, "fragments": frag, "merged": merged}
            for lam in [] if args.cost_only else weights:
                runs = [(name, lines, lam) for name, lines in sets.items()]
                if lam == weights[0]:  # LSD sees both edges of a painted line: twice the true length
                    runs.append(("true, 2 lambda_l", sc.lines, 2 * lam))
                for name, lines, weight in runs:
                    t = time.perf_counter()
                    res = jaxwarp.correct_video(sc.frames, sc.focal, faces=sc.faces, masks=sc.masks,
                                                lines=lines, line=weight)
                    ev = metrics.evaluate(res.meshes, sc)
                    lb = ev["details"]["line_bend"]
                    row = dict(size=size, seed=seed, line=weight, lines=name, **describe(lines),
                               bend=ev["line_bend"], bend_max=lb["max"], face=ev["face_error"],
                               wobble=ev["wobble"], seconds=time.perf_counter() - t)
                    rows.append(row)
                    summary.setdefault((size, lam, name), []).append(row)
                    print(f"{size} seed {seed} lambda_l {lam:g} {name:9s}: {row['segments']:.0f} segments, "
                          f"bend p95 {row['bend']:.3f} max {row['bend_max']:.3f}, face {row['face']:.3f}, "
                          f"wobble {row['wobble']:.3f} ({row['seconds']:.0f} s)", flush=True)
    load1 = os.getloadavg()[0]

    if args.cost_only:
        weights = []
    out = [f"# python -m bench.lines {' '.join(sys.argv[1:])}".rstrip(), "",
           f"commit {commit}; {len(seeds)} seed(s) x {args.frames} frames, {args.heads} heads moving to the "
           f"corners, 105 deg; true faces and masks; `full` mode, default preset; load {load0:.1f} at the "
           f"start, {load1:.1f} at the end.", "",
           "## Line bend (mean over seeds; p95 over lines and frames, px)", "",
           "| size | lambda_l | true | fragments | merged | merged - true | face error true / fragments / merged "
           "| wobble p99 true / fragments / merged |",
           "|---|---|---|---|---|---|---|---|"]
    for size in args.sizes.split(","):
        for lam in weights:
            names = ("true", "fragments", "merged")
            b = {k: np.mean([r["bend"] for r in summary[(size, lam, k)]]) for k in names}
            f = {k: np.mean([r["face"] for r in summary[(size, lam, k)]]) for k in names}
            wb = {k: np.mean([r["wobble"] for r in summary[(size, lam, k)]]) for k in names}
            d = b["merged"] - b["true"]
            out.append(f"| {size} | {lam:g} | {b['true']:.3f} | {b['fragments']:.3f} | **{b['merged']:.3f}** | "
                       f"{d:+.3f} ({'met' if d <= TARGET else 'MISSED'}) | "
                       + " / ".join(f"{f[k]:.3f}" for k in names) + " | "
                       + " / ".join(f"{wb[k]:.3f}" for k in names) + " |")
    if weights:
        lam = weights[0]
        out += ["", f"The merged lines hold both edges of each painted line, about twice the true lines' length: "
                f"against the true lines at 2 lambda_l = {2 * lam:g} (mean over seeds: bend p95, face error, wobble p99):", "",
                "| size | true, 2 lambda_l | merged |", "|---|---|---|"]
        for size in args.sizes.split(","):
            t2, mg = summary[(size, lam, "true, 2 lambda_l")], summary[(size, lam, "merged")]
            out.append(f"| {size} | " + " | ".join(
                f"{np.mean([r['bend'] for r in g]):.3f}, {np.mean([r['face'] for r in g]):.3f}, "
                f"{np.mean([r['wobble'] for r in g]):.3f}" for g in (t2, mg)) + " |")
    worst = max((r["bend"] - t["bend"] for r in rows if r["lines"] == "merged"
                 for t in rows if t["lines"] == "true" and (t["size"], t["seed"], t["line"]) == (r["size"], r["seed"], r["line"])),
                default=float("nan"))
    if args.cost_only:
        out = out[:4]  # the header: no solves, no bend
    else:
        out += ["", f"Target: merged within {TARGET} px of true (per scene, worst: {worst:+.3f}, "
                f"{'met' if worst <= TARGET else 'MISSED'}).", "", "## Per scene", "",
                "| size | seed | lambda_l | lines | segments/frame | length-weighted median length px | length px/frame | bend p95 | bend max | face error | wobble p99 |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['size']} | {r['seed']} | {r['line']:g} | {r['lines']} | {r['segments']:.0f} | "
                   f"{r['median_length']:.0f} | {r['length']:.0f} | {r['bend']:.3f} | {r['bend_max']:.3f} | "
                   f"{r['face']:.3f} | {r['wobble']:.3f} |")
    out += ["", "## Cost (ms per frame, the least of the repeats; on a loaded machine compare the ratio)", "",
            "| size | seed | fragments: segments/frame, weighted median px | merged: segments/frame, weighted median px | "
            "tracker ms, fragments | tracker ms, merged | ratio | merging step ms |", "|---|---|---|---|---|---|---|---|"]
    for size, seed, a, b, m, df, dm in cost:
        out.append(f"| {size} | {seed} | {df['segments']:.0f}, {df['median_length']:.0f} | "
                   f"{dm['segments']:.0f}, {dm['median_length']:.0f} | {a:.2f} | {b:.2f} | {b / a:.2f} | {m:.2f} |")
    text = "\n".join(out) + "\n"
    print(text)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
