"""When does a streaming mode wobble? The per-frame wobble of full, sequential and window modes.

    python -m bench.window_wobble                      # scene enter, N = 40, window P = K = 8
    python -m bench.window_wobble --past 4 --lookahead 4 --scene drops

Window mode used to re-solve its P past frames and hold only the frame before them, n - P - 1, at
the mesh already shown: the output was P + 1 interleaved chains, and whatever separated them came
back every P + 1 frames (spikes of 3.3-5.2 px at P = K = 8 on `enter`; autocorrelation 0.60 at lag
P + 1). Now it holds its past at the emitted meshes (`jaxwarp.solve.MeshSolver`). This script
prints, per interior frame t, the largest |m[t+1] - 2 m[t] + m[t-1]| over the mesh
(`jaxwarp.metrics.wobble`'s per_frame), for full, sequential K and window P K on one of
`bench/latency.py`'s scenes, and the window's autocorrelation of that series at lag P + 1 (mean
taken out, over lag 0): near 1 if spikes came back every P + 1 frames.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

import jaxwarp  # noqa: E402
from bench import latency as L  # noqa: E402
from bench._common import git_commit  # noqa: E402
from jaxwarp import metrics  # noqa: E402
from jaxwarp.solve import MeshSolver  # noqa: E402


def stream(cfg, data, mode, past, lookahead) -> np.ndarray:
    s = MeshSolver(cfg, mode=mode, past=past, lookahead=lookahead, n_frames=len(data))
    out = [e for fd in data for e in s.push(fd)] + list(s.finish())
    return np.stack([e.mesh for e in out])


def autocorrelation(series: np.ndarray, lag: int) -> float:
    """The mean-free series' autocorrelation at `lag` over that at 0 (the biased estimator)."""
    x = series - series.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x)) if 0 < lag < len(x) else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="enter", choices=("enter", "drops"))
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--past", type=int, default=8)
    ap.add_argument("--lookahead", type=int, default=8)
    args = ap.parse_args()
    sc = L.make_scenes(args.frames, names=(args.scene,))[args.scene]
    cfg = jaxwarp.make_config("default", height=sc.height, width=sc.width)
    data = [jaxwarp.frame_data(cfg, sc.focal_at(i), sc.faces[i], sc.masks[i], sc.lines[i])
            for i in range(sc.n_frames)]
    print(f"commit {git_commit()}: scene {args.scene}, {sc.n_frames} frames "
          f"{sc.width}x{sc.height}, mesh {cfg.cols}x{cfg.rows}")
    runs = {
        "full": jaxwarp.solve_meshes(cfg, data, mode="full").meshes,
        f"sequential K={args.lookahead}": stream(cfg, data, "sequential", 0, args.lookahead),
        f"window P={args.past} K={args.lookahead}": stream(cfg, data, "window", args.past,
                                                           args.lookahead),
    }
    np.set_printoptions(precision=2, linewidth=200, suppress=True)
    for label, m in runs.items():
        w = metrics.wobble(m)
        print(f"{label:22s} wobble p99 {w['p99']:.3f} px, max {w['max']:.2f} px; per frame t = 1 .."
              f" {len(m) - 2}:\n  {w['per_frame']}")
    w = metrics.wobble(runs[f"window P={args.past} K={args.lookahead}"])["per_frame"]
    lags = {k: autocorrelation(w, k) for k in range(1, len(w) // 2)}
    best = max(lags, key=lags.get)
    print(f"window: autocorrelation of the per-frame wobble at lag P + 1 = {args.past + 1}: "
          f"{lags.get(args.past + 1, float('nan')):.2f}; largest at lag {best} "
          f"({lags[best]:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
