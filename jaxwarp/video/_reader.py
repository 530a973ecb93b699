"""Reading: decode a video one frame at a time, and check that the stream is whole."""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from ._common import TruncatedVideoError, VideoError, VideoWarning, _av, _one_line, codec_threads
from ._orientation import upright
from ._probe import VideoInfo, open_input, probe, video_stream

__all__ = ["Frame", "VideoReader", "read_video"]

_FORMATS = {np.dtype(np.uint8): "rgb24", np.dtype(np.uint16): "rgb48le"}


@dataclass
class Frame:
    """One decoded frame: `image` (H, W, 3) RGB (uint8, or uint16 for `dtype=np.uint16`), its
    `index`, `pts` and `time` (s)."""

    image: np.ndarray
    index: int
    pts: int | None
    time: float | None


class VideoReader:
    """Decode a video one frame at a time.

    >>> with VideoReader("in.mp4") as r:
    ...     for frame in r:          # (H, W, 3) uint8 RGB
    ...         ...

    `frames()` yields `Frame` objects with timestamps. Nothing but the current frame is held.

    Args:
        path: the video file.
        upright: yield display-oriented frames (see `upright`); else storage orientation.
        info: its `probe` result, when the caller has it already.
        threads: decoder threads; None lets FFmpeg choose (one per core). Decoding uses frame
            and slice threads (`thread_type` "AUTO") and a threaded colour conversion.
        dtype: `np.uint8` (RGB 0..255) or `np.uint16` (RGB 0..65535; keeps a 10- or 12-bit
            stream's precision).
        allow_truncated: what to do when the stream ends before the frame count the container
            declares (a cut or damaged file): False raises `TruncatedVideoError` naming the file
            and both counts once the last frame is out; True warns (`VideoWarning`) and ends
            there, and a decoding error after the first frame ends the stream the same way.
    """

    def __init__(self, path: str, *, upright: bool = False, info: VideoInfo | None = None,
                 threads: int | None = None, dtype=np.uint8, allow_truncated: bool = False):
        self.path = os.fspath(path)
        dt = np.dtype(dtype)
        if dt not in _FORMATS:
            raise ValueError(f"dtype must be uint8 or uint16, got {dt}")
        if threads is not None and int(threads) < 1:
            raise ValueError(f"threads must be >= 1 or None, got {threads}")
        self.info = info if info is not None else probe(self.path)
        self.upright = bool(upright)
        self.dtype = dt
        self.allow_truncated = bool(allow_truncated)
        self.frames_decoded = 0
        self._threads = codec_threads(threads)
        self._container = None

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the frames this reader yields."""
        return self.info.display_size if self.upright else (self.info.width, self.info.height)

    def __len__(self) -> int:
        return self.info.frame_count

    def frames(self) -> Iterator[Frame]:
        c = open_input(self.path)
        self._container = c
        try:
            s = video_stream(c, self.path)
            s.thread_type = "AUTO"
            s.codec_context.thread_count = self._threads or 0
            yield from self._decode(c, s)
        finally:
            c.close()
            self._container = None

    def _decode(self, c, s) -> Iterator[Frame]:
        av = _av()
        fmt = _FORMATS[self.dtype]
        conv = {"threads": self._threads or 0}
        index = discarded = 0
        self.frames_decoded = 0
        try:
            for pkt in c.demux(s):
                if pkt.size and pkt.is_discard:
                    discarded += 1  # dropped by an edit list: declared, never shown
                for vf in s.decode(pkt):
                    img = vf.to_ndarray(format=fmt, **conv)
                    if self.upright:
                        img = upright(img, self.info.rotation)
                    t = float(vf.pts * vf.time_base) if vf.pts is not None and vf.time_base else None
                    yield Frame(img, index, vf.pts, t)
                    index += 1
                    self.frames_decoded = index
        except av.error.FFmpegError as exc:
            if not (self.allow_truncated and index > 0):
                raise VideoError(f"cannot decode {self.path} at frame {index}: "
                                 f"{_one_line(exc)}") from exc
            warnings.warn(f"{self.path}: decoding stopped at frame {index} "
                          f"({_one_line(exc)}); the frames before it are kept",
                          VideoWarning, stacklevel=3)
            return
        expected = self.info.frames_expected
        if expected is not None and index + discarded < expected:
            err = TruncatedVideoError(self.path, index, expected)
            if not self.allow_truncated:
                raise err
            warnings.warn(str(err).split(";")[0] + f"; keeping the {index} frames",
                          VideoWarning, stacklevel=3)

    def __iter__(self) -> Iterator[np.ndarray]:
        for f in self.frames():
            yield f.image

    def close(self) -> None:
        if self._container is not None:
            self._container.close()
            self._container = None

    def __enter__(self) -> "VideoReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_video(path: str, *, upright: bool = False, dtype=np.uint8,
               allow_truncated: bool = False) -> np.ndarray:
    """Convenience: decode a whole (small) video into an (N, H, W, 3) array."""
    with VideoReader(path, upright=upright, dtype=dtype, allow_truncated=allow_truncated) as r:
        frames = list(r)
    if not frames:
        raise VideoError(f"{path} has no decodable frames")
    return np.stack(frames)
