"""Start-up: how long until a new run's first frame, with and without compiled code on disk.

Two fresh processes share a new, empty compilation cache directory (`JAXWARP_CACHE_DIR`): the
first compiles the solve and writes it there, the second finds it. Each streams a 640x480 clip
(two faces, wall lines, the default preset's 65 x 49 mesh) through `MeshSolver` in sequential
mode with K = 8 and reports the time from the solver's creation to the first emitted frame
(the frames' data are made beforehand: only the solver is timed), with `precompile()` started
in the background at creation, as a pipeline would while its first frames are perceived.

    python -m bench.startup
    python -m bench.startup --no-precompile --mode window --past 4 --lookahead 4
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from bench._common import ROOT, git_commit

CHILD = r"""
import json, sys, threading, time
t0 = time.perf_counter()
import numpy as np
import jaxwarp
from jaxwarp.solve import MeshSolver
from bench import _problems as P
t_import = time.perf_counter() - t0
a = json.loads(sys.argv[1])
cfg = jaxwarp.make_config("default", height=480, width=640)
n = a["lookahead"] + 4
faces = P.face_boxes(n, 480, 640, 90.0)
lines = P.wall_lines(faces, 480, 640, spacing=40.0)
focal = jaxwarp.projection.focal_from_fov(103, 480, 640)
frames = [jaxwarp.frame_data(cfg, focal, faces[t], None, lines[t]) for t in range(n)]
t1 = time.perf_counter()
s = MeshSolver(cfg, a["mode"], past=a["past"], lookahead=a["lookahead"])
ready = []
if a["precompile"]:
    th = s.precompile(frames[0])
    w = threading.Thread(target=lambda: (th.join(), ready.append(time.perf_counter() - t1)))
    w.start()
first = None
solves = []
for fd in frames:
    t = time.perf_counter()
    out = s.push(fd)
    if out:
        solves.append(time.perf_counter() - t)
    if out and first is None:
        first = time.perf_counter() - t1
if a["precompile"]:
    w.join()
list(s.finish())
print(json.dumps(dict(import_s=t_import, first_frame_s=first, compiles=s.stats.compiles,
                      ready_s=ready[0] if ready else None, solve_s=float(np.median(solves[1:])),
                      total_s=time.perf_counter() - t0)))
"""


def child(spec: dict, env: dict) -> dict:
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(proc.stderr[-3000:])
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_s"] = time.perf_counter() - t
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mode", default="sequential")
    ap.add_argument("--past", type=int, default=0)
    ap.add_argument("--lookahead", type=int, default=8)
    ap.add_argument("--no-precompile", action="store_true")
    args = ap.parse_args()
    spec = dict(mode=args.mode, past=args.past, lookahead=args.lookahead,
                precompile=not args.no_precompile)
    print(f"commit {git_commit()}: {args.mode} P={args.past} K={args.lookahead}, precompile "
          f"{spec['precompile']}, load {os.getloadavg()[0]:.1f}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, JAXWARP_CACHE_DIR=tmp)
        for run in ("first run (empty cache)", "second run (cache written by the first)"):
            r = child(spec, env)
            ready = "" if r["ready_s"] is None else f"solve ready after {r['ready_s']:.2f} s, "
            print(f"{run}: first frame {r['first_frame_s']:.2f} s after the solver's creation "
                  f"({ready}{r['compiles']} compiles; a later solve {r['solve_s']:.2f} s); "
                  f"import {r['import_s']:.2f} s; process {r['process_s']:.1f} s; load "
                  f"{os.getloadavg()[0]:.1f}", flush=True)
        off = child(spec, dict(os.environ, JAXWARP_CACHE_DIR="off"))
        print(f"cache off: first frame {off['first_frame_s']:.2f} s; load "
              f"{os.getloadavg()[0]:.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
