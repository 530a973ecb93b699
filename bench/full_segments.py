"""Full mode in segments against one joint block: the largest vertex difference per (S, M).

`full_segments` solves a long video in blocks of S emitted frames plus M frames of lookahead,
the frame before each block held at its emitted mesh. This measures how far its meshes are from
the single block over the whole video on `bench/_problems.py`'s moving heads and wall lines (one
head leaves for a while and comes back as a new track), at 1080p with the default preset.

    python -m bench.full_segments                                  # 1000 frames, three (S, M)
    python -m bench.full_segments --frames 600 --sm 64,64 32,96 --results bench/results/full_segments.md
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np


import jaxwarp  # noqa: E402
from jaxwarp.projection import focal_from_fov  # noqa: E402
from jaxwarp.solve import full_segments, time_bucket  # noqa: E402

from bench import _problems as P  # noqa: E402
from bench._common import git_commit  # noqa: E402


def clip(n: int, height: int, width: int, cfg) -> list:
    """The frames' energy data: two heads, the second away for 15 % of the clip, then back as a
    new track; wall lines cut out of the face regions."""
    focal = focal_from_fov(103, height, width)
    faces = P.face_boxes(n, height, width, 0.28 * height)
    for t in range(n):
        if 0.3 * n <= t < 0.45 * n:
            faces[t] = [f for f in faces[t] if f[0] != 1]
        elif t >= 0.45 * n:
            faces[t] = [(9 if f[0] == 1 else f[0], *f[1:]) for f in faces[t]]
    lines = P.wall_lines(faces, height, width, spacing=height / 12)
    return [jaxwarp.frame_data(cfg, focal, faces[t], None, lines[t]) for t in range(n)]


def meshes(cfg, fds, segment: int, margin: int) -> tuple[np.ndarray, float]:
    t = time.time()
    out = np.concatenate([s.meshes for s in full_segments(cfg, fds, segment, margin)])
    return out, time.time() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--preset", default="default")
    ap.add_argument("--sm", nargs="+", default=["64,64", "128,128", "256,512"],
                    help="segment,margin pairs")
    ap.add_argument("--results", default=None, help="write a markdown table here")
    args = ap.parse_args()
    load0, t0, commit = os.getloadavg(), time.time(), git_commit()  # the code this run uses
    cfg = jaxwarp.make_config(args.preset, height=args.height, width=args.width)
    fds = clip(args.frames, args.height, args.width, cfg)
    ref, secs = meshes(cfg, fds, args.frames, 0)
    print(f"one block of {args.frames} frames: {secs:.0f} s", flush=True)
    rows = []
    for sm in args.sm:
        S, M = (int(v) for v in sm.split(","))
        got, secs = meshes(cfg, fds, S, M)
        d = np.abs(got - ref).max(axis=(1, 2, 3))
        rows.append((S, M, time_bucket(S + M), float(d.max()), float(np.median(d)), secs))
        print(f"S={S} M={M}: max {d.max():.4f} px, median {np.median(d):.4f} px, {secs:.0f} s",
              flush=True)
    if args.results:
        load1 = os.getloadavg()
        cmd = "python -m bench.full_segments " + " ".join(sys.argv[1:])
        lines = [
            "# Full mode in segments against one joint block",
            "",
            f"`{cmd}` at commit {commit}: {args.frames} frames at {args.width}x"
            f"{args.height}, preset {args.preset} ({cfg.cols} x {cfg.rows} mesh, lambda_t "
            f"{cfg.temporal:g}); {os.cpu_count()} cores, load average {load0[0]:.1f} at the start "
            f"and {load1[0]:.1f} at the end, {(time.time() - t0) / 60:.0f} min; jax "
            f"{jaxwarp.solve._core.jax.__version__}.",
            "",
            "S frames emitted per block, M frames of lookahead, T the padded block length. The "
            "difference is the largest |vertex difference| over all frames from the single block.",
            "",
            "| S | M | T | max diff (px) | median diff (px) | seconds |",
            "|---|---|---|---|---|---|",
        ]
        lines += [f"| {S} | {M} | {T} | {mx:.4f} | {md:.4f} | {s:.0f} |"
                  for S, M, T, mx, md, s in rows]
        with open(args.results, "w") as fh:
            fh.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
