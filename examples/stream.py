"""A low-latency pipeline for a camera or an editing tool that owns its loop, one frame at a time.

    python examples/stream.py in.mp4 out.mp4 --fov 103 [--lookahead 8] [--stride 1]
    python examples/stream.py                  # the demo's synthetic clip, into stream_out.mp4

This is what `jaxwarp correct --mode sequential` does, written out: each decoded frame is pushed
into a `jaxwarp.Corrector`, which perceives it (faces with track ids, the subject mask, tracked
lines), reduces it to mesh-level data, solves and renders. Frame n comes back once frame
n + lookahead has arrived, with its mesh and what the solve reported; it is written with the
timestamp that travelled along with it (`meta`). Only the frames whose meshes are not out yet are
held, so memory does not grow with the video. Audio, fps, timestamps and rotation come from the
input (`source=`), and the output appears under its name only when it is complete.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import jaxwarp
from jaxwarp import video
from jaxwarp.projection import focal_from_fov


def correct_stream(src: str, dst: str, fov: float, lookahead: int = 8, stride: int = 1,
                   **settings) -> int:
    """Correct `src` into `dst` in one pass; returns the number of frames written. `settings`
    are `Config` fields (e.g. rows=33, cols=45 for a coarser, faster mesh)."""
    info = video.probe(src)
    width, height = info.display_size
    focal = focal_from_fov(fov, height, width)
    corrector = jaxwarp.Corrector(mode="sequential", lookahead=lookahead, stride=stride,
                                  **settings)
    with video.VideoReader(src, upright=True, info=info) as reader, video.VideoWriter(
            dst, width, height, source=info, upright=True, preset="veryfast") as writer:
        for fr in reader.frames():
            for index, frame, mesh, frame_info in corrector.push(fr.image, focal, meta=fr.pts):
                writer.write(frame, pts=frame_info.meta)
        for index, frame, mesh, frame_info in corrector.finish():
            writer.write(frame, pts=frame_info.meta)
        return writer.frames_written


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("src", nargs="?", help="input video (default: the demo's synthetic clip)")
    ap.add_argument("dst", nargs="?", default="stream_out.mp4")
    ap.add_argument("--fov", type=float, default=None, help="diagonal field of view, degrees")
    ap.add_argument("--lookahead", type=int, default=8)
    ap.add_argument("--stride", type=int, default=1)
    args = ap.parse_args()
    src, fov = args.src, args.fov
    if src is None:  # a short synthetic wide-angle clip with faces, as `jaxwarp demo` makes
        from jaxwarp.synthetic import make_scene

        scene = make_scene(640, 480, 30, heads=3, fov=105.0)
        src = os.path.join(tempfile.mkdtemp(prefix="jaxwarp-stream-"), "input.mp4")
        video.write_frames_as_video(src, scene.frames, fps=30.0)
        fov = 105.0 if fov is None else fov
    if fov is None:
        ap.error("give --fov (the diagonal field of view of the input)")
    n = correct_stream(src, args.dst, fov, args.lookahead, args.stride)
    print(f"wrote {args.dst}: {n} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
