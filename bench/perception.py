"""Benchmark the perception stage: ms per frame per stage, face recall and false alarms.

Renders synthetic wide-angle clips with real face textures (``jaxwarp.testing``: the
astronaut portrait and LFW faces from scikit-image, placed on a stereographic canvas and mapped
to a 100-degree perspective frame) at 640x480, 1024x768 and 1920x1080, runs
``jaxwarp.perception.Perception`` on them, and prints

- amortised ms per frame for face detection, face tracking, segmentation, and line detection
  plus tracking and merging (the detector runs on key frames only; its cost is spread over all
  frames), each frame's time being the least over ``--repeat`` identical runs, and the part of
  the lines' time spent merging collinear fragments (``LineTracker.merge_ms``);
- the detector's own cost per call and LSD's per call;
- face recall over visible faces at least ``--min-face`` px across (IoU >= 0.4 with the true box),
  false faces per 100 frames (reported boxes overlapping no true face), and id switches.

Usage::

    python -m bench.perception                      # all three sizes, 60 frames per clip
    python -m bench.perception --sizes 1024x768 --frames 30
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


from jaxwarp.perception import FaceTracker, LineTracker, Perception, box_iou  # noqa: E402
from jaxwarp.testing import (  # noqa: E402
    FaceMotion,
    Occluder,
    astronaut_face,
    lfw_face,
    render_clip,
    vary_face,
)


def clips(height: int, width: int, n: int) -> dict[str, list]:
    """The benchmark clips at one size: (motions, occluders, pan) per clip name."""
    ast = astronaut_face()
    v = [vary_face(ast, s) for s in range(12)]
    moving = [
        FaceMotion(v[0], (0.30, 0.45), (0.62, 0.50), 0.14, 0.16),  # crosses the centre
        FaceMotion(v[1], (0.08, 0.10), (0.16, 0.14), 0.06),  # top-left corner, small
        FaceMotion(v[2], (0.93, 0.88), (0.86, 0.84), 0.07, roll=10),  # bottom-right corner
        FaceMotion(v[3], (1.04, 0.30), (0.80, 0.30), 0.09, start=n // 4),  # enters from the right
        FaceMotion(v[4], (0.20, 0.80), (-0.08, 0.85), 0.08, stop=n),  # leaves at the left
        FaceMotion(lfw_face(3, 120), (0.70, 0.12), (0.72, 0.16), 0.10),  # another person
    ]
    occ = (Occluder((0.36, 0.25, 0.56, 0.75), n // 2, n // 2 + 3),)
    crowd = []
    for k in range(10):
        gx, gy = k % 5, k // 5
        cx, cy = 0.1 + 0.2 * gx, 0.28 + 0.45 * gy
        crowd.append(FaceMotion(v[k % 12], (cx, cy), (cx + 0.03, cy - 0.02), 0.05 + 0.01 * (k % 3)))
    return {
        "moving": [moving, occ, (1.0, 0.3), 2.0],
        "crowd": [crowd, (), (0.5, 0.0), 1.0],
        "empty": [[], (), (1.5, 0.5), 2.0],
    }


def score(faces_per_frame, truth, min_face: float) -> dict[str, float]:
    """Recall over visible faces >= min_face px wide, false faces per 100 frames, id switches."""
    hits = total = false = switches = 0
    last_id: dict[int, int] = {}
    for faces, gt, vis in zip(faces_per_frame, truth.boxes, truth.visible):
        boxes = np.array([f[1:] for f in faces]).reshape(-1, 4)
        ids = [f[0] for f in faces]
        keys = list(gt)
        gtb = np.array([gt[k] for k in keys]).reshape(-1, 4)
        iou = box_iou(gtb, boxes) if len(keys) and len(faces) else np.zeros((len(keys), len(faces)))
        for r, k in enumerate(keys):
            w = gtb[r, 2] - gtb[r, 0]
            best = int(iou[r].argmax()) if len(faces) else -1
            matched = best >= 0 and iou[r, best] >= 0.4
            if matched:
                if k in last_id and last_id[k] != ids[best]:
                    switches += 1
                last_id[k] = ids[best]
            if vis[k] >= 0.5 and w >= min_face:
                total += 1
                hits += int(matched)
        if len(faces):
            false += int((iou.max(axis=0) < 0.2).sum()) if len(keys) else len(faces)
    n = max(len(faces_per_frame), 1)
    return {"recall": hits / max(total, 1), "faces": total, "false_per_100": 100.0 * false / n,
            "id_switches": switches}


def run_size(height: int, width: int, n: int, min_face: float, every_frame: bool = False,
             repeat: int = 1) -> dict:
    """Render the clips at one size, run perception, and collect timings and scores.

    Each clip runs ``repeat`` times (the runs are identical: the pipeline is deterministic); a
    stage's time on a frame is the least over the runs, which discounts other processes on a
    shared machine, as ``timeit`` does. With ``every_frame`` the scores of a tracker that runs the
    detector on every frame are added (``every_frame`` per clip), to compare with key frames.
    """
    out: dict = {"size": f"{width}x{height}", "clips": {}, "repeat": repeat}
    stage_sum: dict[str, float] = {}
    frames_total = 0
    det_calls = det_ms = 0.0
    for name, (motions, occ, pan, shake) in clips(height, width, n).items():
        t = time.perf_counter()
        frames, truth = render_clip(height, width, motions, n, occluders=occ, pan=pan, seed=1, shake=shake)
        render_s = time.perf_counter() - t
        p = Perception()
        p.process(frames[0])  # warm-up: sessions and allocations
        best: list[dict[str, float]] = [{} for _ in frames]
        detected = [False] * len(frames)
        for _ in range(max(1, repeat)):
            p.reset()
            faces = []
            for k, frame in enumerate(frames):
                obs = p.process(frame)
                faces.append(obs.faces)
                for stage, v in {**p.timings, "line_merge": p.line_tracker.merge_ms}.items():
                    best[k][stage] = min(best[k].get(stage, np.inf), v)
                detected[k] = p.face_tracker.detected_last
        for k in range(len(frames)):
            for stage, v in best[k].items():
                stage_sum[stage] = stage_sum.get(stage, 0.0) + v
            if detected[k]:
                det_calls += 1
                det_ms += best[k]["face_detection"]
        frames_total += len(frames)
        out["clips"][name] = {**score(faces, truth, min_face), "render_s": round(render_s, 1)}
        if every_frame:
            ft = FaceTracker(detect_every=1)
            t = time.perf_counter()
            faces1 = [ft.update(f) for f in frames]
            out["clips"][name]["every_frame"] = {**score(faces1, truth, min_face),
                                                 "ms_per_frame": (time.perf_counter() - t) / len(frames) * 1e3}
    out["ms_per_frame"] = {k: v / frames_total for k, v in stage_sum.items()}
    ms = out["ms_per_frame"]
    out["ms_per_frame"]["faces_and_masks"] = ms["face_detection"] + ms["face_tracking"] + ms["segmentation"]
    out["detector_ms_per_call"] = det_ms / max(det_calls, 1)
    out["detector_calls_per_frame"] = det_calls / frames_total
    # LSD alone, per call, on this size.
    lt = LineTracker()
    from jaxwarp.perception._frames import FlowFrame  # noqa: PLC0415

    ff = FlowFrame.from_rgb(frames[0], lt.detect_side)
    lt._detect_flow(ff)
    runs = []
    for _ in range(5):
        t = time.perf_counter()
        lt._detect_flow(FlowFrame.from_rgb(frames[0], lt.detect_side))
        runs.append((time.perf_counter() - t) * 1e3)
    out["lsd_ms_per_call"] = min(runs)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="640x480,1024x768,1920x1080")
    ap.add_argument("--frames", type=int, default=60, help="frames per clip")
    ap.add_argument("--min-face", type=float, default=30.0, help="smallest face (px) counted in recall")
    ap.add_argument("--repeat", type=int, default=3, help="runs per clip; timings take the least per frame")
    ap.add_argument("--every-frame", action="store_true",
                    help="also score a tracker that detects on every frame (slow)")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args(argv)
    results = []
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.lower().split("x"))
        r = run_size(h, w, args.frames, args.min_face, args.every_frame, args.repeat)
        results.append(r)
        ms = r["ms_per_frame"]
        print(f"{r['size']}: ms/frame  detection {ms['face_detection']:.1f}  tracking {ms['face_tracking']:.1f}  "
              f"segmentation {ms['segmentation']:.1f}  lines {ms['lines']:.1f} (of which merging "
              f"{ms['line_merge']:.1f})  |  faces+masks "
              f"{ms['faces_and_masks']:.1f}  |  detector {r['detector_ms_per_call']:.1f} ms/call on "
              f"{100 * r['detector_calls_per_frame']:.0f}% of frames, LSD {r['lsd_ms_per_call']:.1f} ms/call")
        for name, c in r["clips"].items():
            print(f"    {name:7s} recall {100 * c['recall']:.1f}% of {c['faces']} faces >= {args.min_face:.0f}px, "
                  f"false faces {c['false_per_100']:.2f}/100 frames, id switches {c['id_switches']}")
            if "every_frame" in c:
                e = c["every_frame"]
                print(f"            detector on every frame: recall {100 * e['recall']:.1f}%, false faces "
                      f"{e['false_per_100']:.2f}/100 frames, id switches {e['id_switches']}, "
                      f"{e['ms_per_frame']:.1f} ms/frame")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
