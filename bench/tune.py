"""Tune the default preset's weights on the training set of the scene suite, and nothing else.

Scenes: `jaxwarp.synthetic.training` (the only scene set this script imports; the held-out set is
for bench/quality.py to report on), true faces, masks and lines, `full` mode. A coordinate search
over the chosen `Config` fields (weights on a log scale, the taper's radii on a linear one) starts
from the current preset and keeps a step when it lowers

    score = mean face error + sum_j (4 max(0, m_j / limit_j - 1) + 0.02 m_j / limit_j)

with the limits of the metrics m_j (far-line bend p95, beside-face bend p95, wobble p99) inside
the issue's targets, so that a held-out set has room; the small linear part prefers, of two
settings with about the same face error, the one whose lines bend less; a setting under which
a scene's solve does not converge is rejected. Each step is tried up and down; the step shrinks
when neither helps. The best fields are printed as a dict to paste into `_DEFAULT` in
jaxwarp/_config.py, with the CG iterations of the first scenes before and after (the solve's
tolerance tol_px is in px, so stiffer weights cost iterations). Rerun it after the solver, the
border or the line handling change.

    python -m bench.tune                       # 6 scenes x 48 frames, 3 rounds (~1 h on 2 cores)
    python -m bench.tune --scenes 3 --frames 24 --rounds 1     # a quick look
    python -m bench.tune --params face,line --set temporal=128  # some fields, others fixed
    python -m bench.tune --grid face=48,64 --grid temporal=181,256 --rounds 0   # a grid only
    python -m bench.tune --modes full,sequential ...   # score full and sequential K = 8 pooled

With `--grid` the product of the listed values is scored first (the other fields at their
start values), and the coordinate search, if `--rounds` > 0, starts from the grid's best.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import time

from jaxwarp import PRESETS
from jaxwarp.synthetic import training  # the training set only: never the held-out set

from . import tune_eval as E
from ._common import git_commit

LIMITS = {"far_bend": 0.10, "beside_bend": 0.6, "wobble": 0.06}
LOG_FIELDS = ("face", "line", "temporal", "coherence", "smooth", "edge", "scale", "accel",
              "anchor")
LINEAR_STEP = 0.5  # the taper's radii


def objective(summary: dict) -> float:
    """Mean face error, plus 4 x the relative excess of each metric over its limit and 0.02 x
    each metric relative to its limit; infinite where a scene's solve did not converge (a
    diverged solve is scaled back toward the grid and would look like a trade)."""
    if not summary.get("converged", True):
        return math.inf
    rel = [summary[k] / lim for k, lim in LIMITS.items()]
    return summary["face_error"] + sum(4.0 * max(0.0, r - 1.0) + 0.02 * r for r in rel)


MODES = ["full"]  # the modes each trial solves in (--modes); their scenes are pooled


def evaluate(scenes, overrides: dict, log=print) -> dict:
    results = []
    for mode in MODES:
        got = [E.run(sc, mode=mode, **overrides) for sc in scenes]
        for sc, r in zip(scenes, got):
            if not r["converged"]:
                log(f"  {sc.name} ({mode}): the solve did not converge (estimated error "
                    f"{r['error_px']:.3g} px; face error {r['face_error']:.3f})")
        if len(MODES) > 1:
            log(f"  {mode}: {_fmt(E.pool(got))}")
        results += got
    return dict(E.pool(results), converged=all(r["converged"] for r in results))


def _fmt(summary: dict) -> str:
    return (f"face {summary['face_error']:.3f} (worst {summary['face_worst']:.3f}, dropped "
            f"{summary['face_dropped']:.3f}, rest {summary['face_present']:.3f}), far "
            f"{summary['far_bend']:.3f}, beside {summary['beside_bend']:.3f}, wobble "
            f"{summary['wobble']:.3f}, border {summary['border']:.3f}")


def search(scenes, start: dict, params: list[str], rounds: int, log,
           budget: float = math.inf) -> tuple[dict, dict]:
    """The coordinate search; it stops after `rounds` rounds or once `budget` seconds are spent
    (the trial under way finishes)."""
    t_start = time.perf_counter()
    best = dict(start)
    best_sum = evaluate(scenes, best, log)
    best_obj = objective(best_sum)
    log(f"start {best}: {_fmt(best_sum)}; score {best_obj:.4f}")
    steps = {p: (2.0 if p in LOG_FIELDS else LINEAR_STEP) for p in params}
    for rnd in range(rounds):
        for p in params:
            if time.perf_counter() - t_start > budget:
                log(f"budget of {budget:.0f} s spent: stopping in round {rnd} before {p}")
                return best, best_sum
            improved = False
            for direction in (+1, -1):
                trial = dict(best)
                if p in LOG_FIELDS:
                    trial[p] = float(best[p]) * steps[p] ** direction
                else:
                    trial[p] = max(0.0, float(best[p]) + direction * steps[p])
                if p == "line_taper_outer" and trial[p] < trial.get("line_taper_inner", 0.0):
                    continue
                if p == "line_taper_inner" and trial[p] > trial.get("line_taper_outer", 0.0):
                    continue
                t0 = time.perf_counter()
                s = evaluate(scenes, trial, log)
                obj = objective(s)
                log(f"round {rnd} {p}={trial[p]:.4g}: {_fmt(s)}; score {obj:.4f} "
                    f"({time.perf_counter() - t0:.0f} s)")
                if obj < best_obj - 1e-4:
                    best, best_sum, best_obj, improved = trial, s, obj, True
                    break
            if not improved:
                steps[p] = math.sqrt(steps[p]) if p in LOG_FIELDS else steps[p] / 2
    return best, best_sum


def grid_search(scenes, start: dict, grid: dict, log) -> tuple[dict, dict]:
    """Score every combination of the `grid` values (a dict field -> list), the other fields at
    `start`; return the best by `objective` and its summary."""
    best, best_sum, best_obj = None, None, math.inf
    for values in itertools.product(*grid.values()):
        trial = dict(start, **dict(zip(grid, values)))
        t0 = time.perf_counter()
        s = evaluate(scenes, trial, log)
        obj = objective(s)
        log(f"grid {', '.join(f'{k}={v:.4g}' for k, v in zip(grid, values))}: {_fmt(s)}; "
            f"score {obj:.4f} ({time.perf_counter() - t0:.0f} s)")
        if obj < best_obj:
            best, best_sum, best_obj = trial, s, obj
    if best is None:  # nothing converged
        best, best_sum = dict(start), evaluate(scenes, start, log)
    log(f"grid best: {best}; score {best_obj:.4f}")
    return best, best_sum


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenes", type=int, default=training.COUNT, help="training scenes 0 .. n-1")
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--params", default="face,line,temporal,coherence,line_taper_inner,"
                    "line_taper_outer", help="Config fields to tune")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="start value of a field (repeatable); default: the default preset")
    ap.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2,...",
                    help="score the product of these values first (repeatable)")
    ap.add_argument("--limits", default="",
                    help="the score's limits, e.g. far_bend=0.125,wobble=0.06 (default: LIMITS)")
    ap.add_argument("--budget", type=float, default=math.inf,
                    help="stop the search after this many seconds (default: no limit)")
    ap.add_argument("--modes", default="full",
                    help="modes each trial solves in, pooled (e.g. full,sequential: sequential K = 8)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "tune.md"))
    args = ap.parse_args()
    MODES[:] = [m for m in args.modes.split(",") if m]
    params = [p for p in args.params.split(",") if p]
    for item in filter(None, args.limits.split(",")):
        k, _, v = item.partition("=")
        if k not in LIMITS:
            raise SystemExit(f"--limits: unknown metric {k!r}; choose from {sorted(LIMITS)}")
        LIMITS[k] = float(v)
    start = {k: v for k, v in PRESETS["default"].items() if k in params or k in LOG_FIELDS}
    for item in args.set:
        k, _, v = item.partition("=")
        start[k] = True if v == "True" else False if v == "False" else float(v)
    for p in params:
        start.setdefault(p, 0.0)
    lines: list[str] = []

    def log(msg):
        print(msg, flush=True)
        lines.append(msg)

    log(f"# bench/tune.py --scenes {args.scenes} --frames {args.frames} --rounds {args.rounds} "
        f"--params {args.params} --budget {args.budget:g}"
        + "".join(f" --grid {g}" for g in args.grid)
        + (f" --limits {args.limits}" if args.limits else "")
        + (f" --modes {args.modes}" if args.modes != "full" else "") + "".join(f" --set {s}" for s in args.set))
    log(f"commit {git_commit()}, load {os.getloadavg()[0]:.1f}; training scenes 0-"
        f"{args.scenes - 1}, 640x480, limits {LIMITS}")
    scenes = [training.scene(i, 640, 480, args.frames, pixels=False) for i in range(args.scenes)]
    cfg0 = E.config(scenes[0], **start)
    log(f"fast solve against full mode: {E.check_fast(cfg0, E.frame_datas(cfg0, scenes[0])):.1e} px")
    t0 = time.perf_counter()
    start0 = dict(start)
    if args.grid:
        grid = {}
        for item in args.grid:
            k, _, v = item.partition("=")
            grid[k] = [float(x) for x in v.split(",") if x]
        start, summary = grid_search(scenes, start, grid, log)
        best = start
    if args.rounds > 0 or not args.grid:
        best, summary = search(scenes, start, params, args.rounds, log, args.budget)
    iters = []
    for ov in (start0, best):
        cfg = [E.config(sc, **ov) for sc in scenes[:3]]
        iters.append([E.cg_iterations(c, E.frame_datas(c, sc)) for c, sc in zip(cfg, scenes)])
    log(f"\nbest after {time.perf_counter() - t0:.0f} s: {best}")
    log(f"training: {_fmt(summary)}")
    log(f"CG iterations (first 3 scenes, tol_px {cfg0.tol_px}): start {iters[0]}, best {iters[1]}")
    log(f"load at the end {os.getloadavg()[0]:.1f}")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        f.write("\n".join(f"    {x}" if not x.startswith("#") else x for x in lines) + "\n")


if __name__ == "__main__":
    main()
