"""A small test and demo clip writer: frames (or a moving gradient) with a sine-tone audio track."""

from __future__ import annotations

import os
from fractions import Fraction
from typing import Iterator, Sequence

import numpy as np

from ..video._common import _av
from ..video._outputs import commit_partial, partial_path

__all__ = ["tone_clip"]


def tone_clip(path: str, frames: int | Iterator[np.ndarray] | Sequence[np.ndarray] = 10, *,
              width: int = 64, height: int = 48, fps: float | Fraction = 30,
              rotation: int = 0, audio_rate: int | None = 16000, audio_codec: str = "aac",
              tone_hz: float = 440.0, codec: str = "libx264", crf: int = 18,
              preset: str = "medium", pix_fmt: str | None = None) -> str:
    """Write a small test/demo clip: the given frames (or a moving gradient), a sine-tone audio
    track as long as the video (or none when `audio_rate` is None), and a display rotation.

    The frames are in storage orientation, (H, W, 3) RGB uint8, or uint16 for a high-bit-depth
    `pix_fmt` (e.g. "yuv420p10le"). Streams: `frames` may be an iterator (long clips).
    """
    av = _av()
    fps = Fraction(fps).limit_denominator(1_000_000)
    if isinstance(frames, int):
        n = frames

        def gen():
            yy, xx = np.mgrid[0:height, 0:width]
            for i in range(n):
                img = np.empty((height, width, 3), np.uint8)
                img[..., 0] = (xx * 255 // max(1, width - 1) + 7 * i) % 256
                img[..., 1] = (yy * 255 // max(1, height - 1)) % 256
                img[..., 2] = (40 + 20 * i) % 256
                yield img
        it = gen()
    else:
        it = iter(frames)
    tmp = partial_path(path)
    out = av.open(tmp, "w")
    try:
        opts = {"crf": str(crf), "preset": preset} if codec in ("libx264", "libx265") else {}
        if codec == "libx265":
            opts["x265-params"] = "log-level=error"
        vs = out.add_stream(codec, rate=fps, options=opts)
        vs.width, vs.height = width, height
        vs.pix_fmt = pix_fmt or ("yuv420p" if width % 2 == 0 and height % 2 == 0 else "yuv444p")
        if rotation:
            vs.set_display_rotation(rotation)
        aus = None
        if audio_rate:
            aus = out.add_stream(audio_codec, rate=int(audio_rate), layout="mono")
            a_frame = aus.codec_context.frame_size or 1024
            a_pos = 0
        count = 0
        for img in it:
            img = np.asarray(img)
            deep = img.dtype == np.uint16
            vf = av.VideoFrame.from_ndarray(
                np.ascontiguousarray(img, dtype=np.uint16 if deep else np.uint8),
                format="rgb48le" if deep else "rgb24")
            vf.pts = count
            vf.time_base = 1 / fps
            out.mux(vs.encode(vf))
            count += 1
            if aus is not None:
                # Audio up to the end of this frame.
                end = int(round(count / fps * audio_rate))
                while a_pos + a_frame <= end:
                    t = (a_pos + np.arange(a_frame)) / audio_rate
                    x = (0.25 * np.sin(2 * np.pi * tone_hz * t)).astype(np.float32)[None]
                    af = av.AudioFrame.from_ndarray(x, format="flt", layout="mono")
                    af.sample_rate = int(audio_rate)
                    af.pts = a_pos
                    af.time_base = Fraction(1, int(audio_rate))
                    out.mux(aus.encode(af))
                    a_pos += a_frame
        if aus is not None:
            end = int(round(count / fps * audio_rate))
            if end > a_pos:
                t = (a_pos + np.arange(end - a_pos)) / audio_rate
                x = (0.25 * np.sin(2 * np.pi * tone_hz * t)).astype(np.float32)[None]
                af = av.AudioFrame.from_ndarray(x, format="flt", layout="mono")
                af.sample_rate = int(audio_rate)
                af.pts = a_pos
                af.time_base = Fraction(1, int(audio_rate))
                out.mux(aus.encode(af))
            out.mux(aus.encode(None))
        out.mux(vs.encode(None))
        out.close()
        commit_partial(tmp, path)
    except BaseException:
        try:
            out.close()
        except Exception:
            pass
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise
    return path
