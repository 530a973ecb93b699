"""Does a long stream grow the solver's memory? Python heap of a MeshSolver over many frames.

    python -m bench.stream_state                    # 6000 frames, window P = K = 8, two faces
    python -m bench.stream_state --frames 20000 --mode sequential --past 0

A camera pipeline pushes frames for hours, so everything the solver keeps per frame must be
dropped once no later window needs it. This pushes a small repeating clip (a 7 x 9 mesh, so that
thousands of solves take a minute or two; what the solver keeps per frame does not depend on the
mesh except for the meshes themselves) and prints the Python heap that `tracemalloc` traces after
every 1000 frames, counted from frame 100 (after the compiles), and the growth per frame over the
second half of the run. An earlier StreamingSolver kept about 1.75 kB per frame (the slot map,
similarity and error of every frame pushed; the similarity row was a view that kept its window's
whole (T, F, 4) array alive). Now the clip's two faces change their track ids every 8 frames
(`--new-tracks`, on by default), so that the slot assigner, the gap filler's last sightings and
the face slots all see a stream of tracks that come and go.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import tracemalloc

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

from bench._common import git_commit  # noqa: E402
from jaxwarp import make_config  # noqa: E402
from jaxwarp.energy import frame_data  # noqa: E402
from jaxwarp.solve import MeshSolver  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=6000)
    ap.add_argument("--mode", default="window", choices=("window", "sequential", "per_frame"))
    ap.add_argument("--past", type=int, default=8)
    ap.add_argument("--lookahead", type=int, default=8)
    ap.add_argument("--same-tracks", dest="new_tracks", action="store_false",
                    help="the same two track ids throughout")
    args = ap.parse_args()
    cfg = make_config("default", height=120, width=160, rows=7, cols=9)
    base = [[(0, 12.0 + 3 * t, 14.0, 42.0 + 3 * t, 50.0), (1, 100.0, 60.0, 130.0, 92.0)]
            for t in range(8)]

    def frame(t):  # with --new-tracks the ids move on every 8 frames: tracks come and go
        off = 2 * (t // 8) if args.new_tracks else 0
        return frame_data(cfg, 70.0, [(tid + off, *box) for tid, *box in base[t % 8]])

    st = MeshSolver(cfg, mode=args.mode, past=args.past, lookahead=args.lookahead)
    for t in range(100):
        st.push(frame(t))
    print(f"commit {git_commit()}: {args.mode} P={st.past} K={st.lookahead}, {args.frames} frames "
          f"after 100 warm-up frames", flush=True)
    tracemalloc.start()
    t0, points = time.time(), []
    for t in range(1, args.frames + 1):
        st.push(frame(t))
        if t % 1000 == 0 or t == args.frames:
            points.append((t, tracemalloc.get_traced_memory()[0]))
            print(f"{t:>7} frames: {points[-1][1] / 1e6:6.2f} MB traced  "
                  f"[{time.time() - t0:.0f} s]", flush=True)
    half = [p for p in points if p[0] >= args.frames / 2]
    if len(half) >= 2:
        (n0, b0), (n1, b1) = half[0], half[-1]
        print(f"growth over frames {n0}..{n1}: {(b1 - b0) / max(n1 - n0, 1):.1f} bytes per frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
