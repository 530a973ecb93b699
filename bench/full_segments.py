"""Full mode on a long clip against one joint block: the largest vertex difference, time, memory.

`MeshSolver(mode="full")` solves a clip longer than `FULL_BLOCK` frames by block Gauss-Seidel
(both neighbours held) with a coarse correction in time (`jaxwarp.solve._schedule`). This
measures how far its meshes are from the single block over the whole clip on
`bench/_problems.py`'s moving heads and wall lines (one head leaves for a while and comes back as
a new track), at 1080p with the default preset, and the peak RSS of each (each in a child
process of its own: the joint block of a long clip does not fit 2 GB, which is why full mode
works in blocks).

    python -m bench.full_segments                        # 1000 frames at 1920x1080
    python -m bench.full_segments --frames 400 --height 360 --width 640 --results out.md
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import jaxwarp
from bench import _problems as P
from bench._common import ROOT, git_commit
from jaxwarp.projection import focal_from_fov

CHILD = r"""
import json, sys, time
import numpy as np
import jaxwarp
from bench.full_segments import clip
from jaxwarp.solve import BlockDriver, MeshSolver, SlotAssigner
from jaxwarp.solve._gaps import MAX_GAP
args = json.loads(sys.argv[1])
cfg = jaxwarp.make_config(args["preset"], height=args["height"], width=args["width"])
fds = clip(args["frames"], args["height"], args["width"], cfg)
def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
rss0 = hwm()
t = time.time()
if args["which"] == "joint":
    a = SlotAssigner(reserve=MAX_GAP)
    slots = [a.assign(fd.face_ids.tolist()) for fd in fds]
    res = BlockDriver(cfg).solve(fds, slots, T=len(fds))
    X, info = res.X, dict(iterations=res.iterations, converged=res.converged)
else:
    s = MeshSolver(cfg, "full", n_frames=len(fds))
    for fd in fds:
        s.push(fd)
    X = np.stack([e.mesh for e in s.finish()]) - s.grid
    st = s.stats
    info = dict(iterations=st.iterations, solves=st.solves, converged=st.converged,
                sweep_change=st.sweep_change, coarse_change=st.coarse_change)
secs = time.time() - t
np.save(args["out"], X)
print(json.dumps(dict(seconds=secs, rss_before_mb=rss0, peak_rss_mb=hwm(), **info)))
"""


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


def run(which: str, args, out: str) -> dict:
    spec = dict(which=which, out=out, frames=args.frames, height=args.height, width=args.width,
                preset=args.preset)
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)], cwd=ROOT,
                          capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"{which} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--preset", default="default")
    ap.add_argument("--results", default=None, help="write a markdown table here")
    args = ap.parse_args()
    load0, t0, commit = os.getloadavg(), time.time(), git_commit()  # the code this run uses
    cfg = jaxwarp.make_config(args.preset, height=args.height, width=args.width)
    with tempfile.TemporaryDirectory() as tmp:
        ours = run("full", args, os.path.join(tmp, "full.npy"))
        print(f"full mode: {json.dumps(ours)}", flush=True)
        joint = run("joint", args, os.path.join(tmp, "joint.npy"))
        print(f"one joint block: {json.dumps(joint)}", flush=True)
        d = np.abs(np.load(os.path.join(tmp, "full.npy")) - np.load(os.path.join(tmp, "joint.npy")))
        d = d.max(axis=(1, 2, 3))
    load1 = os.getloadavg()
    print(f"max vertex difference {d.max():.4f} px, median {np.median(d):.4f} px; load "
          f"{load0[0]:.1f} -> {load1[0]:.1f}")
    if args.results:
        cmd = "python -m bench.full_segments " + " ".join(sys.argv[1:])
        lines = [
            "# Full mode on a long clip against one joint block",
            "",
            f"`{cmd}` at commit {commit}: {args.frames} frames at {args.width}x{args.height}, "
            f"preset {args.preset} ({cfg.cols} x {cfg.rows} mesh, lambda_t {cfg.temporal:g}); "
            f"{os.cpu_count()} cores, load average {load0[0]:.1f} at the start and "
            f"{load1[0]:.1f} at the end, {(time.time() - t0) / 60:.0f} min.",
            "",
            "Full mode: blocks of 128 frames (one compile), a forward sweep, then cycles of a "
            "coarse correction in time and a Gauss-Seidel sweep with both neighbours held, "
            "until a cycle changes less than 0.02 px. Peak RSS is each child process's own "
            "(VmHWM), the solve of in-memory frame data only (no decoding, no rendering).",
            "",
            "| solve | seconds | CG iterations | block solves | peak RSS (MB) | max / median "
            "vertex diff from the joint block (px) |",
            "|---|---|---|---|---|---|",
            f"| full mode (MeshSolver) | {ours['seconds']:.0f} | {ours['iterations']} | "
            f"{ours['solves']} | {ours['peak_rss_mb']:.0f} | {d.max():.4f} / {np.median(d):.4f} |",
            f"| one joint block | {joint['seconds']:.0f} | {joint['iterations']} | 1 | "
            f"{joint['peak_rss_mb']:.0f} | 0 / 0 |",
            "",
            f"Per sweep, the largest vertex change: "
            f"{', '.join(f'{v:.4f}' for v in ours['sweep_change'])} px; per coarse step, the "
            f"largest correction: {', '.join(f'{v:.4f}' for v in ours['coarse_change'])} px.",
        ]
        with open(args.results, "w") as fh:
            fh.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
