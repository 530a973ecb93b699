"""Decode and encode speed of `jaxwarp.video` on a 1080p clip: threaded against the settings
before threading was asked for, and against one thread.

    python -m bench.video_io                    # 1920x1080, 48 frames, 3 repeats
    python -m bench.video_io --frames 96 --repeats 5 --size 1280x720

The clip: a panning textured scene with sensor noise, H.264 (libx264 crf 18, preset veryfast),
made once in a temporary folder. Decode = `VideoReader` frames to RGB arrays (the colour
conversion included). Encode = RGB arrays into an mp4 with the CLI's defaults (libx264 crf 18,
preset medium), the flush included. Arms, run interleaved, each `--repeats` times (median fps):

- decode `threads=None`: `VideoReader` as it is (frame + slice threads, threaded conversion);
  it already asked for `thread_type` "AUTO" before this bench, so there is no separate "before".
- decode `threads=1`: one decoder thread.
- encode before: the encoder as `VideoWriter` opened it before (PyAV's default thread type,
  slice threads only), on PyAV directly.
- encode `threads=None`: `VideoWriter` as it is (frame + slice threads).
- encode `threads=1`: one encoder thread.

Speed is given as fps and as a ratio to the "before" (encode) or the one-thread (decode) arm of
the same run, with the load average; the machine's other work moves the fps, the ratios less so.
Writes bench/results/video_io.md and video_io.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from fractions import Fraction

from bench._common import ROOT, git_commit

RESULTS = os.path.join(ROOT, "bench", "results")


def make_clip(path: str, width: int, height: int, n: int, seed: int = 0) -> str:
    """A panning smooth-noise texture with moving bars and per-frame sensor noise."""
    import cv2
    import numpy as np

    from jaxwarp import video as V

    rng = np.random.default_rng(seed)
    pad = 8 * n
    tex = rng.integers(0, 256, (height + pad, width + 2 * pad, 3), dtype=np.uint8)
    tex = cv2.GaussianBlur(tex, (0, 0), 1.5)
    tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX)

    def frames():
        for i in range(n):
            img = tex[i * 8 // 2: i * 8 // 2 + height, 2 * i: 2 * i + width].astype(np.int16)
            x0 = (37 * i) % width
            img[:, x0: x0 + width // 20] += 60
            img += rng.integers(-6, 7, img.shape, dtype=np.int16)
            yield np.clip(img, 0, 255).astype(np.uint8)

    with V.VideoWriter(path, width, height, 30, crf=18, preset="veryfast") as w:
        for f in frames():
            w.write(f)
    return path


def decode_fps(path: str, threads: int | None) -> tuple[float, list]:
    from jaxwarp import video as V

    t = time.perf_counter()
    frames = [f for f in V.VideoReader(path, threads=threads)]
    return len(frames) / (time.perf_counter() - t), frames


def encode_fps_before(path: str, frames, fps: int = 30) -> float:
    """The encoder as `VideoWriter` opened it before threading was asked for."""
    import av
    import numpy as np

    h, w = frames[0].shape[:2]
    t = time.perf_counter()
    out = av.open(path, "w")
    vs = out.add_stream("libx264", rate=fps, options={"crf": "18", "preset": "medium"})
    vs.width, vs.height, vs.pix_fmt = w, h, "yuv420p"
    vs.codec_context.time_base = Fraction(1, fps)
    for i, img in enumerate(frames):
        vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
        vf.pts = i
        for pkt in vs.encode(vf):
            out.mux(pkt)
    for pkt in vs.encode(None):
        out.mux(pkt)
    out.close()
    return len(frames) / (time.perf_counter() - t)


def encode_fps(path: str, frames, threads: int | None, fps: int = 30) -> float:
    from jaxwarp import video as V

    h, w = frames[0].shape[:2]
    t = time.perf_counter()
    with V.VideoWriter(path, w, h, fps, crf=18, preset="medium", threads=threads) as wr:
        for img in frames:
            wr.write(img)
    return len(frames) / (time.perf_counter() - t)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    load0 = os.getloadavg()
    runs = {k: [] for k in ("decode threads=None", "decode threads=1", "encode before",
                            "encode threads=None", "encode threads=1")}
    with tempfile.TemporaryDirectory() as d:
        src = os.path.join(d, "src.mp4")
        t = time.perf_counter()
        make_clip(src, width, height, args.frames)
        print(f"clip {width}x{height}, {args.frames} frames, {os.path.getsize(src) / 1e6:.1f} MB,"
              f" made in {time.perf_counter() - t:.1f} s")
        frames = None
        for r in range(args.repeats):
            for threads in (None, 1):
                fps, frames = decode_fps(src, threads)
                runs[f"decode threads={threads}"].append(fps)
            runs["encode before"].append(encode_fps_before(os.path.join(d, "b.mp4"), frames))
            for threads in (None, 1):
                runs[f"encode threads={threads}"].append(
                    encode_fps(os.path.join(d, f"e{threads}.mp4"), frames, threads))
            print(f"repeat {r + 1}: " + ", ".join(f"{k} {v[-1]:.1f}" for k, v in runs.items()))
            frames = None
    load1 = os.getloadavg()
    med = {k: statistics.median(v) for k, v in runs.items()}
    ref = {"decode threads=None": "decode threads=1", "decode threads=1": "decode threads=1",
           "encode before": "encode before", "encode threads=None": "encode before",
           "encode threads=1": "encode before"}
    rows = [(k, med[k], min(v), max(v), med[k] / med[ref[k]], ref[k]) for k, v in runs.items()]
    head = (f"# Video decode and encode speed\n\n`python -m bench.video_io --size {args.size} "
            f"--frames {args.frames} --repeats {args.repeats}` at commit {git_commit()}, "
            f"{os.cpu_count()} CPUs ({platform.processor() or platform.machine()}), load average "
            f"{load0[0]:.1f} at the start and {load1[0]:.1f} at the end.\n\n")
    table = ["| arm | fps (median) | min - max | ratio | against |", "|---|---|---|---|---|"]
    table += [f"| {k} | {m:.1f} | {lo:.1f} - {hi:.1f} | {ratio:.2f} | {against} |"
              for k, m, lo, hi, ratio, against in rows]
    md = head + "\n".join(table) + "\n"
    print(md)
    if not args.no_write:
        os.makedirs(RESULTS, exist_ok=True)
        with open(os.path.join(RESULTS, "video_io.md"), "w") as f:
            f.write(md)
        with open(os.path.join(RESULTS, "video_io.json"), "w") as f:
            json.dump({"size": args.size, "frames": args.frames, "repeats": args.repeats,
                       "load": [load0[0], load1[0]], "cpus": os.cpu_count(),
                       "commit": git_commit(), "fps": runs, "median_fps": med}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
