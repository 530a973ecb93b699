"""Writing: encode RGB frames into a video file as they come, atomically, with the audio copied."""

from __future__ import annotations

import contextlib
import os
import warnings
from fractions import Fraction
from typing import Sequence

import numpy as np

from ._audio import AudioCopy
from ._common import VideoError, VideoWarning, _av, _one_line, codec_threads
from ._orientation import normalise_rotation, to_storage
from ._outputs import check_output, commit_partial, discard_partial, partial_path
from ._probe import VideoInfo, pix_fmt_bits

__all__ = ["VideoWriter", "write_frames_as_video", "pick_pix_fmt"]

_ENCODER_FOR = {"h264": "libx264", "hevc": "libx265", "mpeg4": "mpeg4", "vp9": "libvpx-vp9",
                "vp8": "libvpx", "av1": "libaom-av1", "mjpeg": "mjpeg"}
_SKIP_TAGS = {"major_brand", "minor_version", "compatible_brands", "encoder", "handler_name",
              "vendor_id", "duration"}
_FORMATS = {np.dtype(np.uint8): "rgb24", np.dtype(np.uint16): "rgb48le"}


def _pick_codec(codec: str | None, source: VideoInfo | None) -> str:
    av = _av()
    wanted = codec or (_ENCODER_FOR.get(source.codec) if source is not None else None) or "libx264"
    for name in (wanted, "libx264", "h264", "mpeg4"):
        try:
            av.codec.Codec(name, "w")
            return name
        except Exception:
            continue
    raise VideoError(f"no usable video encoder (tried {wanted})")


def _encoder_formats(codec_name: str) -> set[str]:
    try:
        return {f.name for f in (_av().codec.Codec(codec_name, "w").video_formats or ())}
    except Exception:
        return set()


def pick_pix_fmt(codec_name: str, width: int, height: int, bit_depth: int = 8) -> tuple[str, int]:
    """The pixel format to encode `width` x `height` frames with, and its bit depth.

    4:2:0 where the size is even, else 4:4:4 so that the size is exact; at `bit_depth` > 8 the
    10- (or 12-) bit variant where the encoder has one (libx264 and libx265 do), else 8 bits.
    """
    base = "yuv420p" if (width % 2 == 0 and height % 2 == 0) else "yuv444p"
    if codec_name == "mpeg4":
        base = "yuv420p"
    if bit_depth > 8:
        have = _encoder_formats(codec_name)
        for bits in sorted({min(int(bit_depth), 12), 10}, reverse=True):
            if f"{base}{bits}le" in have:
                return f"{base}{bits}le", bits
    return base, 8


class VideoWriter:
    """Encode RGB frames into a video file, atomically.

    Frames go to a hidden partial file beside `path` (see `partial_path`, which also removes the
    stale partials of killed runs); `close()` flushes the encoder, copies the rest of the audio
    and renames the partial onto `path`, which gets the permissions the umask gives. `abort()`
    (or leaving a `with` block by an exception) removes it. The audio packets of `audio_from` (a
    file path) are copied untouched (no re-encoding), interleaved with the video as it is written.

    Args:
        path: output file; its extension picks the container (.mp4, .mov, .mkv, ...).
        width, height: frame size that `write` receives.
        fps: frame rate (Fraction or float).
        time_base: time base of the `pts` given to `write`; default 1/fps.
        codec: encoder (libx264, libx265, ...); default follows `source.codec` (H.264 -> libx264,
            HEVC -> libx265), else libx264.
        crf: constant rate factor for x264/x265 (default 18, visually lossless).
        pix_fmt: encoder pixel format; default from the size and `bit_depth` (`pick_pix_fmt`).
        bit_depth: bits per component to encode; default the source's (10-bit input stays
            10-bit where the encoder can, else a `VideoWarning` says it is written as 8-bit).
            `write` takes uint16 frames to fill the extra bits; uint8 frames into a high-bit-depth
            file are encoded at 8-bit precision, with one warning.
        rotation: display rotation (degrees CCW) written to the output's display matrix.
        upright: frames given to `write` are display-oriented; they are turned back to storage
            orientation by `rotation` before encoding.
        source: a `VideoInfo` to take fps, time base, rotation, bit depth, metadata and audio from.
        audio_from: path of a file whose first audio stream is copied; default `source.path`.
        threads: encoder threads; None lets the encoder choose (one or more per core). Encoding
            uses frame and slice threads (`thread_type` "AUTO").
    """

    def __init__(self, path: str, width: int, height: int, fps: float | Fraction | None = None, *,
                 time_base: Fraction | None = None, codec: str | None = None, crf: int = 18,
                 preset: str = "medium", pix_fmt: str | None = None, bit_depth: int | None = None,
                 rotation: int | None = None, upright: bool = False,
                 source: VideoInfo | None = None, audio_from: str | None = None,
                 copy_audio: bool = True, metadata: dict | None = None,
                 threads: int | None = None):
        # Nothing to clean up until the partial file exists (a failed open leaves a writer that
        # `abort`, `close` and `__del__` handle quietly).
        self._closed = True
        self._tmp = self._out = self._audio = self._vs = None
        av = _av()
        self.path = os.fspath(path)
        check_output(self.path)
        if source is not None and os.path.exists(self.path) and os.path.samefile(
                self.path, source.path):
            raise VideoError(f"output {self.path} is the input; choose another output path")
        if threads is not None and int(threads) < 1:
            raise ValueError(f"threads must be >= 1 or None, got {threads}")
        threads = codec_threads(threads)
        if fps is None:
            fps = source.fps if source is not None else Fraction(30, 1)
        self.fps = Fraction(fps).limit_denominator(1_000_000)
        if self.fps <= 0:
            raise VideoError(f"frame rate must be positive, got {fps}")
        if time_base is None:
            time_base = source.time_base if source is not None else 1 / self.fps
        self.time_base = Fraction(time_base)
        self.rotation = normalise_rotation(
            rotation if rotation is not None else (source.rotation if source is not None else 0))
        self.upright = bool(upright)
        self.width, self.height = int(width), int(height)
        self.baked_rotation = False  # kept for callers of PyAV < 18; av >= 18 writes the matrix
        sw, sh = (self.height, self.width) if (self.upright and self.rotation % 180) else (
            self.width, self.height)
        self._storage_size = (sw, sh)
        self.frames_written = 0
        self._last_pts = None
        self._warned_depth = False
        self._tmp = partial_path(self.path)
        self._closed = False
        try:
            self._out = av.open(self._tmp, "w")
        except Exception as exc:
            self._abort_quiet()
            raise VideoError(f"cannot write {self.path}: {_one_line(exc)}") from exc
        with self._failing():
            codec_name = _pick_codec(codec, source)
            self._open_video(codec_name, sw, sh, crf, preset, pix_fmt, bit_depth, source, threads)
            self._copy_tags(source, metadata)
            if audio_from is None and source is not None:
                audio_from = source.path
            if copy_audio and audio_from is not None:
                self._audio = AudioCopy.open(audio_from, self._out, self.path)

    def _open_video(self, codec_name, sw, sh, crf, preset, pix_fmt, bit_depth, source,
                    threads) -> None:
        opts = {}
        if codec_name in ("libx264", "libx265"):
            opts = {"crf": str(int(crf)), "preset": preset}
            if codec_name == "libx265":
                opts["x265-params"] = "log-level=error"
        vs = self._out.add_stream(codec_name, rate=self.fps, options=opts)
        vs.width, vs.height = sw, sh
        wanted = int(bit_depth) if bit_depth is not None else (
            source.bit_depth if source is not None else 8)
        if pix_fmt is None:
            pix_fmt, got = pick_pix_fmt(codec_name, sw, sh, wanted)
            if got < wanted:
                what = f"{source.path} is {wanted}-bit" if source is not None and bit_depth is None \
                    else f"{wanted}-bit output was asked for"
                warnings.warn(f"{what}, but the {codec_name} encoder has no {wanted}-bit format: "
                              f"{self.path} is written as {got}-bit (libx264 and libx265 keep "
                              f"{wanted} bits)", VideoWarning, stacklevel=3)
        vs.pix_fmt = pix_fmt
        self.pix_fmt = pix_fmt
        self.bit_depth = pix_fmt_bits(pix_fmt)
        vs.codec_context.time_base = self.time_base
        vs.thread_type = "AUTO"
        vs.codec_context.thread_count = int(threads) if threads else 0
        if self.rotation:
            vs.set_display_rotation(self.rotation)
        if codec_name == "libx265" and self._out.format.name in ("mp4", "mov"):
            vs.codec_tag = "hvc1"  # plays in QuickTime / Apple players
        self._vs = vs

    def _copy_tags(self, source: VideoInfo | None, metadata: dict | None) -> None:
        tags = {}
        if source is not None:
            tags.update({k: v for k, v in source.metadata.items() if k not in _SKIP_TAGS})
        if metadata:
            tags.update(metadata)
        for k, v in tags.items():
            try:
                self._out.metadata[k] = str(v)
            except Exception:
                pass
        if source is not None:
            lang = source.video_metadata.get("language")
            if lang:
                self._vs.metadata["language"] = lang

    # -- video -------------------------------------------------------------------------------
    def write(self, frame: np.ndarray, pts: int | None = None) -> None:
        """Encode one (H, W, 3) RGB frame, uint8 or uint16 (0..65535, for a high-bit-depth
        output); `pts` in `time_base` units (default: index/fps)."""
        if self._closed or self._out is None:
            raise VideoError(f"cannot write {self.path}: the writer is closed")
        av = _av()
        img = np.asarray(frame)
        if img.dtype not in _FORMATS or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"frames must be (H, W, 3) uint8 or uint16, got {img.shape} "
                             f"{img.dtype}")
        if img.shape[:2] != (self.height, self.width):
            raise ValueError(f"frame is {img.shape[1]}x{img.shape[0]}, the writer was opened "
                             f"for {self.width}x{self.height}")
        if img.dtype == np.uint8 and self.bit_depth > 8 and not self._warned_depth:
            self._warned_depth = True
            warnings.warn(f"{self.path} is {self.bit_depth}-bit but its frames come as 8-bit: "
                          f"it holds 8-bit precision (give uint16 frames to keep "
                          f"{self.bit_depth} bits)", VideoWarning, stacklevel=2)
        if self.upright and self.rotation:
            img = to_storage(img, self.rotation)
        if pts is None or (self._last_pts is not None and pts <= self._last_pts):
            # Default or repaired timestamps: frame index in 1/fps steps, kept strictly increasing.
            step = 1 / (self.fps * self.time_base)
            pts = int(round(self.frames_written * step))
            if self._last_pts is not None and pts <= self._last_pts:
                pts = self._last_pts + 1
        vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format=_FORMATS[img.dtype])
        vf.pts = int(pts)
        vf.time_base = self.time_base
        try:
            for pkt in self._vs.encode(vf):
                self._out.mux(pkt)
            if self._audio is not None:
                self._audio.mux_until(float(pts * self.time_base) + 0.5)
        except Exception as exc:
            raise VideoError(f"cannot write {self.path}: {_one_line(exc)}") from exc
        self._last_pts = int(pts)
        self.frames_written += 1

    def close(self) -> str:
        """Finish the file and rename it onto `path`. Returns `path`."""
        if self._closed:
            return self.path
        with self._failing():
            if self.frames_written == 0:
                raise VideoError(f"cannot write {self.path}: no frames were written")
            for pkt in self._vs.encode(None):
                self._out.mux(pkt)
            if self._audio is not None:
                self._audio.mux_until(None)
            self._out.close()
            self._out = None
            if self._audio is not None:
                self._audio.close()
                self._audio = None
        self._closed = True
        commit_partial(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the partial file; `path` is left as it was."""
        self._abort_quiet()

    @contextlib.contextmanager
    def _failing(self):
        """On any error: remove the partial file and raise one `VideoError` naming the output."""
        try:
            yield
        except VideoError:
            self._abort_quiet()
            raise
        except Exception as exc:
            self._abort_quiet()
            raise VideoError(f"cannot write {self.path}: {_one_line(exc)}") from exc

    def _abort_quiet(self) -> None:
        self._closed = True
        for c in (getattr(self, "_out", None), getattr(self, "_audio", None)):
            if c is not None:
                try:
                    c.close()
                except Exception:
                    pass
        self._out = None
        self._audio = None
        discard_partial(getattr(self, "_tmp", None))

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self):  # a writer dropped without close() leaves no partial file
        try:
            if not getattr(self, "_closed", True):
                self._abort_quiet()
        except Exception:
            pass


def write_frames_as_video(path: str, frames: Sequence[np.ndarray], fps: float = 30.0,
                          **kwargs) -> str:
    """Convenience: encode an in-memory list/array of RGB frames (small clips, tests, demo)."""
    frames = list(frames) if not isinstance(frames, np.ndarray) else frames
    if len(frames) == 0:
        raise VideoError(f"cannot write {path}: no frames")
    h, w = frames[0].shape[:2]
    with VideoWriter(path, w, h, fps, **kwargs) as wr:
        for f in frames:
            wr.write(f)
    return path
