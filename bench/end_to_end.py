"""End to end with perception: `correct_video(frames, focal)` with nothing else given, against
the same call given the scene's true faces, masks and lines (issue 3's criterion: at least 90 % of
the face-error improvement).

    python -m bench.end_to_end            # 40 frames, 640x480, 105 deg, 3 heads
"""

from __future__ import annotations

import argparse
import os
import time

import jaxwarp
from jaxwarp import metrics, synthetic


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--heads", type=int, default=3)
    args = ap.parse_args()
    sc = synthetic.make_scene(n_frames=args.frames, seed=args.seed, heads=args.heads)
    t0 = time.perf_counter()
    given = jaxwarp.correct_video(sc.frames, sc.focal, faces=sc.faces, masks=sc.masks,
                                  lines=sc.lines)
    t1 = time.perf_counter()
    auto = jaxwarp.correct_video(sc.frames, sc.focal)
    t2 = time.perf_counter()
    eg, ea = metrics.evaluate(given.meshes, sc), metrics.evaluate(auto.meshes, sc)
    frac = (1 - ea["face_error"]) / (1 - eg["face_error"])
    print(f"# bench/end_to_end.py --frames {args.frames} --seed {args.seed} --heads {args.heads}"
          f"  (load {os.getloadavg()[0]:.1f})")
    print("| input | face error | line bend p95 px | wobble p99 px | border px | wall s |")
    print("|---|---|---|---|---|---|")
    for name, e, dt in (("true faces, masks, lines", eg, t1 - t0), ("detected (nothing given)", ea, t2 - t1)):
        print(f"| {name} | {e['face_error']:.3f} | {e['line_bend']:.3f} | {e['wobble']:.3f} | "
              f"{e['border']:.3f} | {dt:.1f} |")
    print(f"\nImprovement reached with detection: {100 * frac:.1f} % of the improvement with the "
          f"true inputs (target >= 90 %).")


if __name__ == "__main__":
    main()
