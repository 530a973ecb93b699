"""Video and image I/O: streaming decode/encode with the audio copied untouched, and metadata.

Reading yields RGB frames one at a time (`VideoReader`); writing encodes them as they come
(`VideoWriter`) into a temporary file beside the output, renamed onto the output only when
`close()` succeeds, so an interrupted or failed run never leaves a file that looks complete.

Video frames are decoded in *storage* orientation; the display rotation of the stream (its display
matrix) is reported as `VideoInfo.rotation` (degrees counter-clockwise, as FFmpeg reports it).
`VideoReader(upright=True)` turns frames to display orientation and `VideoWriter(rotation=...,
upright=True)` turns them back before encoding, so the output keeps the input's storage layout and
rotation metadata while the processing sees the picture the way a person does.

Single photos and image sequences are handled by `read_image` / `write_image` and
`ImageSequence`; `exif_focal_px` reads the focal length from a photo's EXIF.
"""

from __future__ import annotations

import contextlib
import glob
import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Iterator, Sequence

import numpy as np

__all__ = [
    "VideoError",
    "VideoInfo",
    "probe",
    "count_frames",
    "VideoReader",
    "VideoWriter",
    "partial_path",
    "upright",
    "to_storage",
    "IMAGE_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "is_image_path",
    "read_image",
    "write_image",
    "ImageSequence",
    "is_image_sequence",
    "read_video",
    "write_frames_as_video",
    "Frame",
    "exif_focal_px",
    "metadata_focal_35mm",
]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
VIDEO_EXTENSIONS = (".mp4", ".mov", ".m4v", ".mkv", ".avi", ".webm")


class VideoError(Exception):
    """A video or image could not be read or written; the message is one line for the user."""


def _av():
    try:
        import av  # noqa: WPS433
    except ImportError as exc:  # pragma: no cover - av is a hard dependency
        raise VideoError("PyAV is not installed: pip install av") from exc
    av.logging.set_level(av.logging.ERROR)
    return av


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


# --------------------------------------------------------------------------------------------
# Metadata
# --------------------------------------------------------------------------------------------


@dataclass
class VideoInfo:
    """What the CLI needs to know about a video file.

    Attributes:
        width, height: storage size of the frames in pixels (before display rotation).
        fps: average frame rate.
        time_base: time base of the video stream (pts units in seconds).
        frame_count: frames in the stream; exact when `frame_count_exact` (counted or read from
            the container's sample table), else estimated from duration and fps.
        duration: video stream duration in seconds.
        rotation: display rotation in degrees counter-clockwise (0, 90, 180 or -90).
        codec: video codec name (h264, hevc, ...). pix_fmt: its pixel format.
        audio_codec, audio_rate, audio_channels, audio_duration: the first audio stream, or None.
        metadata: container-level tags (creation time, location, camera, ...).
        video_metadata: tags on the video stream.
    """

    path: str
    width: int
    height: int
    fps: Fraction
    time_base: Fraction
    frame_count: int
    frame_count_exact: bool
    duration: float
    rotation: int
    codec: str
    pix_fmt: str | None
    bit_rate: int | None
    format_name: str
    audio_codec: str | None = None
    audio_rate: int | None = None
    audio_channels: int | None = None
    audio_duration: float | None = None
    metadata: dict = field(default_factory=dict)
    video_metadata: dict = field(default_factory=dict)

    @property
    def has_audio(self) -> bool:
        return self.audio_codec is not None

    @property
    def display_size(self) -> tuple[int, int]:
        """(width, height) after the display rotation."""
        if self.rotation % 180 != 0:
            return self.height, self.width
        return self.width, self.height


def _open_input(path: str):
    av = _av()
    if not os.path.exists(path):
        raise VideoError(f"cannot read {path}: no such file")
    if os.path.isdir(path):
        raise VideoError(f"cannot read {path}: it is a directory, not a video")
    try:
        return av.open(path, "r")
    except Exception as exc:  # av.error.* subclasses
        raise VideoError(f"cannot read {path}: {_one_line(exc)}") from exc


def _video_stream(container, path: str):
    if not container.streams.video:
        container.close()
        raise VideoError(f"{path} has no video stream")
    return container.streams.video[0]


def _stream_seconds(stream, fallback: float | None = None) -> float | None:
    if stream.duration is not None and stream.time_base is not None:
        return float(stream.duration * stream.time_base)
    return fallback


def _normalise_rotation(deg: float) -> int:
    k = int(round(float(deg) / 90.0)) % 4
    return {0: 0, 1: 90, 2: 180, 3: -90}[k]


def _rotation_of(container, stream) -> int:
    """Display rotation (degrees CCW) from the first decoded frame's display matrix."""
    try:
        for frame in container.decode(stream):
            return _normalise_rotation(frame.rotation or 0)
    except Exception:
        return 0
    return 0


def count_frames(path: str) -> int:
    """Count the video frames exactly by demuxing (no decoding): fast, reads the whole file."""
    c = _open_input(path)
    try:
        s = _video_stream(c, path)
        n = 0
        for pkt in c.demux(s):
            if pkt.size:  # the demuxer's final flush packet is empty
                n += 1
        return n
    finally:
        c.close()


def probe(path: str, exact_count: bool = False) -> VideoInfo:
    """Read a video's metadata. Raises `VideoError` (one line) for unreadable or video-less files.

    The frame count comes from the container (mp4/mov sample tables are exact); with
    `exact_count`, or where the container does not say, the packets are counted.
    """
    c = _open_input(path)
    try:
        s = _video_stream(c, path)
        cc = s.codec_context
        fps = s.average_rate or s.guessed_rate or s.base_rate or Fraction(30, 1)
        fps = Fraction(fps)
        tb = Fraction(s.time_base) if s.time_base is not None else Fraction(1, 90000)
        cont_dur = float(c.duration) / 1e6 if c.duration else None
        duration = _stream_seconds(s, cont_dur) or 0.0
        frames = int(s.frames or 0)
        exact = frames > 0 and c.format.name.startswith("mov")
        audio = c.streams.audio[0] if c.streams.audio else None
        info = VideoInfo(
            path=path,
            width=int(cc.width),
            height=int(cc.height),
            fps=fps,
            time_base=tb,
            frame_count=frames,
            frame_count_exact=exact,
            duration=duration,
            rotation=0,
            codec=cc.name,
            pix_fmt=cc.pix_fmt,
            bit_rate=int(cc.bit_rate) if cc.bit_rate else (int(c.bit_rate) if c.bit_rate else None),
            format_name=c.format.name,
            metadata=dict(c.metadata),
            video_metadata=dict(s.metadata),
        )
        if info.width <= 0 or info.height <= 0:
            raise VideoError(f"cannot read {path}: the video stream has no frame size")
        if audio is not None:
            acc = audio.codec_context
            info.audio_codec = acc.name
            info.audio_rate = int(acc.sample_rate or audio.rate or 0) or None
            info.audio_channels = int(acc.channels) if getattr(acc, "channels", None) else None
            info.audio_duration = _stream_seconds(audio)
        info.rotation = _rotation_of(c, s)
    finally:
        c.close()
    if exact_count or not info.frame_count_exact:
        counted = count_frames(path)
        if counted > 0:
            info.frame_count, info.frame_count_exact = counted, True
        elif info.frame_count <= 0:
            info.frame_count = max(0, int(round(info.duration * float(info.fps))))
    return info


def metadata_focal_35mm(info: VideoInfo) -> float | None:
    """A 35 mm-equivalent focal length found in the video's metadata tags, if any.

    Some phones write it (e.g. QuickTime `com.apple.quicktime.camera.focal_length.35mm_equivalent`).
    """
    for tags in (info.video_metadata, info.metadata):
        for key, value in tags.items():
            k = key.lower()
            if "focal" in k and "35" in k:
                try:
                    v = float(str(value).strip().split()[0])
                except (ValueError, IndexError):
                    continue
                if v > 0:
                    return v
    return None


# --------------------------------------------------------------------------------------------
# Orientation
# --------------------------------------------------------------------------------------------


def upright(frame: np.ndarray, rotation: int) -> np.ndarray:
    """Turn a frame from storage to display orientation (rotation in degrees CCW)."""
    k = int(round(rotation / 90.0)) % 4
    return np.ascontiguousarray(np.rot90(frame, k=k)) if k else frame


def to_storage(frame: np.ndarray, rotation: int) -> np.ndarray:
    """Inverse of `upright`."""
    k = int(round(rotation / 90.0)) % 4
    return np.ascontiguousarray(np.rot90(frame, k=-k)) if k else frame


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


@dataclass
class Frame:
    """One decoded frame: `image` (H, W, 3) uint8 RGB, its `index`, `pts` and `time` (s)."""

    image: np.ndarray
    index: int
    pts: int | None
    time: float | None


class VideoReader:
    """Decode a video one frame at a time.

    >>> with VideoReader("in.mp4") as r:
    ...     for frame in r:          # (H, W, 3) uint8 RGB
    ...         ...

    `frames()` yields `Frame` objects with timestamps. `upright=True` yields display-oriented
    frames (see the module doc). Nothing but the current frame is held.
    """

    def __init__(self, path: str, *, upright: bool = False, info: VideoInfo | None = None,
                 threads: int | None = None):
        self.path = os.fspath(path)
        self.info = info if info is not None else probe(self.path)
        self.upright = bool(upright)
        self._threads = threads
        self._container = None

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the frames this reader yields."""
        return self.info.display_size if self.upright else (self.info.width, self.info.height)

    def __len__(self) -> int:
        return self.info.frame_count

    def frames(self) -> Iterator[Frame]:
        c = _open_input(self.path)
        self._container = c
        try:
            s = _video_stream(c, self.path)
            s.thread_type = "AUTO"
            if self._threads:
                s.codec_context.thread_count = int(self._threads)
            index = 0
            try:
                for vf in c.decode(s):
                    img = vf.to_ndarray(format="rgb24")
                    if self.upright:
                        img = upright(img, self.info.rotation)
                    t = float(vf.pts * vf.time_base) if vf.pts is not None and vf.time_base else None
                    yield Frame(img, index, vf.pts, t)
                    index += 1
            except VideoError:
                raise
            except Exception as exc:
                av = _av()
                if isinstance(exc, (av.error.FFmpegError,)):
                    raise VideoError(f"cannot decode {self.path} at frame {index}: "
                                     f"{_one_line(exc)}") from exc
                raise
        finally:
            c.close()
            self._container = None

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


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def partial_path(path: str) -> str:
    """The temporary file a `VideoWriter` writes before renaming: `.NAME.partial-XXXX.EXT` beside it.

    It starts with a dot and keeps the extension (so the muxer is chosen from it) but does not end
    in the output's name, so it never looks like the finished file.
    """
    d, name = os.path.split(os.path.abspath(path))
    stem, ext = os.path.splitext(name)
    fd, tmp = tempfile.mkstemp(prefix=f".{stem}.partial-", suffix=ext, dir=d)
    os.close(fd)
    return tmp


_ENCODER_FOR = {"h264": "libx264", "hevc": "libx265", "mpeg4": "mpeg4", "vp9": "libvpx-vp9",
                "vp8": "libvpx", "av1": "libaom-av1", "mjpeg": "mjpeg"}
_SKIP_TAGS = {"major_brand", "minor_version", "compatible_brands", "encoder", "handler_name",
              "vendor_id", "duration"}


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


class VideoWriter:
    """Encode RGB frames into a video file, atomically.

    Frames go to `partial_path(path)`; `close()` flushes the encoder, copies the rest of the audio
    and renames the temporary file onto `path`. `abort()` (or leaving a `with` block by an
    exception) removes it. The audio packets of `audio_from` (a file path) are copied untouched
    (no re-encoding), interleaved with the video as it is written.

    Args:
        path: output file; its extension picks the container (.mp4, .mov, .mkv, ...).
        width, height: frame size that `write` receives.
        fps: frame rate (Fraction or float).
        time_base: time base of the `pts` given to `write`; default 1/fps.
        codec: encoder (libx264, libx265, ...); default follows `source.codec` (H.264 -> libx264,
            HEVC -> libx265), else libx264.
        crf: constant rate factor for x264/x265 (default 18, visually lossless).
        rotation: display rotation (degrees CCW) written to the output's display matrix.
        upright: frames given to `write` are display-oriented; they are turned back to storage
            orientation by `rotation` before encoding.
        source: a `VideoInfo` to take fps, time base, rotation, metadata and audio from.
        audio_from: path of a file whose first audio stream is copied; default `source.path`.
    """

    def __init__(self, path: str, width: int, height: int, fps: float | Fraction | None = None, *,
                 time_base: Fraction | None = None, codec: str | None = None, crf: int = 18,
                 preset: str = "medium", pix_fmt: str | None = None, rotation: int | None = None,
                 upright: bool = False, source: VideoInfo | None = None,
                 audio_from: str | None = None, copy_audio: bool = True,
                 metadata: dict | None = None, threads: int | None = None):
        av = _av()
        self.path = os.fspath(path)
        out_dir = os.path.dirname(os.path.abspath(self.path))
        if not os.path.isdir(out_dir):
            raise VideoError(f"cannot write {self.path}: folder {out_dir} does not exist")
        if source is not None and os.path.exists(self.path) and os.path.samefile(
                self.path, source.path):
            raise VideoError(f"output {self.path} is the input; choose another output path")
        if fps is None:
            fps = source.fps if source is not None else Fraction(30, 1)
        self.fps = Fraction(fps).limit_denominator(1_000_000)
        if self.fps <= 0:
            raise VideoError(f"frame rate must be positive, got {fps}")
        if time_base is None:
            time_base = source.time_base if source is not None else 1 / self.fps
        self.time_base = Fraction(time_base)
        self.rotation = _normalise_rotation(
            rotation if rotation is not None else (source.rotation if source is not None else 0))
        self.upright = bool(upright)
        self.width, self.height = int(width), int(height)
        # PyAV < 18 cannot write a display matrix: then upright frames are stored upright and the
        # output has no rotation tag (it displays the same; only the storage layout differs).
        self.baked_rotation = False
        if self.rotation and not hasattr(av.video.stream.VideoStream, "set_display_rotation"):
            if self.upright:
                self.baked_rotation, self.rotation = True, 0
        sw, sh = (self.height, self.width) if (self.upright and self.rotation % 180) else (
            self.width, self.height)
        self._storage_size = (sw, sh)
        self.frames_written = 0
        self._last_pts = None
        self._closed = False
        self._tmp = partial_path(self.path)
        try:
            self._out = av.open(self._tmp, "w")
        except Exception as exc:
            self._cleanup()
            raise VideoError(f"cannot write {self.path}: {_one_line(exc)}") from exc
        with self._failing():
            codec_name = _pick_codec(codec, source)
            opts = {}
            if codec_name in ("libx264", "libx265"):
                opts = {"crf": str(int(crf)), "preset": preset}
                if codec_name == "libx265":
                    opts["x265-params"] = "log-level=error"
            vs = self._out.add_stream(codec_name, rate=self.fps, options=opts)
            vs.width, vs.height = sw, sh
            if pix_fmt is None:
                # 4:2:0 needs even sizes; odd sizes keep full chroma so the size is exact.
                pix_fmt = "yuv420p" if (sw % 2 == 0 and sh % 2 == 0) else "yuv444p"
                if codec_name == "mpeg4":
                    pix_fmt = "yuv420p"
            vs.pix_fmt = pix_fmt
            vs.codec_context.time_base = self.time_base
            if threads:
                vs.codec_context.thread_count = int(threads)
            if self.rotation:
                if not hasattr(vs, "set_display_rotation"):
                    raise VideoError("this PyAV cannot write rotation metadata; pip install "
                                     "'av>=18' or write display-oriented frames (upright=True)")
                vs.set_display_rotation(self.rotation)
            if codec_name == "libx265" and self._out.format.name in ("mp4", "mov"):
                vs.codec_tag = "hvc1"  # plays in QuickTime / Apple players
            self._vs = vs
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
                    vs.metadata["language"] = lang
            # Audio: copy packets from a second demuxer of the source file.
            self._ain = None
            self._apkts = None
            self._aout = None
            self._apending = None
            if audio_from is None and source is not None:
                audio_from = source.path
            if copy_audio and audio_from is not None:
                self._open_audio(audio_from)

    # -- audio -------------------------------------------------------------------------------
    def _open_audio(self, src: str) -> None:
        av = _av()
        try:
            ain = av.open(src, "r")
        except Exception as exc:
            raise VideoError(f"cannot read audio from {src}: {_one_line(exc)}") from exc
        if not ain.streams.audio:
            ain.close()
            return
        a = ain.streams.audio[0]
        try:
            self._aout = self._out.add_stream_from_template(a)
        except Exception as exc:
            ain.close()
            raise VideoError(f"cannot copy the {a.codec_context.name} audio into "
                             f"{os.path.splitext(self.path)[1] or 'this'} container: "
                             f"{_one_line(exc)}") from exc
        self._ain = ain
        self._atb = a.time_base
        self._apkts = (p for p in ain.demux(a) if p.size)

    def _mux_audio_until(self, seconds: float | None) -> None:
        """Mux audio packets whose dts is before `seconds` (all of them when None)."""
        if self._apkts is None:
            return
        while True:
            p = self._apending
            if p is None:
                try:
                    p = next(self._apkts)
                except StopIteration:
                    self._apkts = None
                    return
            t = p.dts if p.dts is not None else p.pts
            if seconds is not None and t is not None and float(t * self._atb) > seconds:
                self._apending = p
                return
            self._apending = None
            p.stream = self._aout
            self._out.mux(p)

    # -- video -------------------------------------------------------------------------------
    def write(self, frame: np.ndarray, pts: int | None = None) -> None:
        """Encode one (H, W, 3) uint8 RGB frame; `pts` in `time_base` units (default: index/fps)."""
        if self._closed:
            raise VideoError("write() after close()")
        av = _av()
        img = np.asarray(frame)
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"frames must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
        if img.shape[:2] != (self.height, self.width):
            raise ValueError(f"frame is {img.shape[1]}x{img.shape[0]}, the writer was opened "
                             f"for {self.width}x{self.height}")
        if self.upright and self.rotation:
            img = to_storage(img, self.rotation)
        if pts is None or (self._last_pts is not None and pts <= self._last_pts):
            # Default or repaired timestamps: frame index in 1/fps steps, kept strictly increasing.
            step = 1 / (self.fps * self.time_base)
            pts = int(round(self.frames_written * step))
            if self._last_pts is not None and pts <= self._last_pts:
                pts = self._last_pts + 1
        vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
        vf.pts = int(pts)
        vf.time_base = self.time_base
        try:
            for pkt in self._vs.encode(vf):
                self._out.mux(pkt)
            self._mux_audio_until(float(pts * self.time_base) + 0.5)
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
            self._mux_audio_until(None)
            self._out.close()
            if self._ain is not None:
                self._ain.close()
                self._ain = None
        os.replace(self._tmp, self.path)
        self._closed = True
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
        for c in (getattr(self, "_out", None), getattr(self, "_ain", None)):
            if c is not None:
                try:
                    c.close()
                except Exception:
                    pass
        self._out = None
        self._ain = None
        self._cleanup()

    def _cleanup(self) -> None:
        try:
            os.remove(self._tmp)
        except OSError:
            pass

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self):  # a writer dropped without close() leaves no partial file
        if not getattr(self, "_closed", True):
            self._abort_quiet()


# --------------------------------------------------------------------------------------------
# Images, sequences and EXIF
# --------------------------------------------------------------------------------------------


def is_image_path(path: str) -> bool:
    return os.path.splitext(str(path))[1].lower() in IMAGE_EXTENSIONS


def _pil():
    try:
        from PIL import Image, ImageOps  # noqa: WPS433
    except ImportError as exc:  # pragma: no cover - Pillow comes with matplotlib
        raise VideoError("Pillow is needed to read photos: pip install pillow") from exc
    return Image, ImageOps


def read_image(path: str, *, apply_orientation: bool = True) -> np.ndarray:
    """Read a photo as (H, W, 3) uint8 RGB, turned upright by its EXIF orientation."""
    Image, ImageOps = _pil()
    if not os.path.isfile(path):
        raise VideoError(f"cannot read {path}: no such file")
    try:
        with Image.open(path) as im:
            if apply_orientation:
                im = ImageOps.exif_transpose(im)
            return np.asarray(im.convert("RGB")).copy()
    except Exception as exc:
        raise VideoError(f"cannot read {path}: {_one_line(exc)}") from exc


def write_image(path: str, image: np.ndarray, *, exif_from: str | None = None,
                quality: int = 95) -> str:
    """Write an RGB image atomically (temporary file, then rename). JPEG keeps `exif_from`'s EXIF,
    with the orientation reset (the pixels are written upright)."""
    Image, _ = _pil()
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in IMAGE_EXTENSIONS:
        raise VideoError(f"cannot write {path}: unknown image extension {ext!r}")
    tmp = partial_path(path)
    try:
        im = Image.fromarray(np.asarray(image, dtype=np.uint8))
        kwargs = {}
        if ext in (".jpg", ".jpeg"):
            kwargs["quality"] = quality
        if exif_from is not None and ext in (".jpg", ".jpeg", ".png", ".webp", ".tif", ".tiff"):
            try:
                with Image.open(exif_from) as src:
                    exif = src.getexif()
                    if exif:
                        exif[0x0112] = 1  # orientation: upright
                        kwargs["exif"] = exif.tobytes()
            except Exception:
                pass
        fmt = {".jpg": "JPEG", ".jpeg": "JPEG", ".png": "PNG", ".tif": "TIFF", ".tiff": "TIFF",
               ".bmp": "BMP", ".webp": "WEBP"}[ext]
        im.save(tmp, format=fmt, **kwargs)
        os.replace(tmp, path)
    except Exception as exc:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise VideoError(f"cannot write {path}: {_one_line(exc)}") from exc
    return path


# EXIF tags (Exif sub-IFD 0x8769)
_EXIF_IFD = 0x8769
_T_FOCAL = 0x920A            # FocalLength (mm)
_T_FOCAL35 = 0xA405          # FocalLengthIn35mmFilm (mm)
_T_FPX_RES = 0xA20E          # FocalPlaneXResolution
_T_FPY_RES = 0xA20F          # FocalPlaneYResolution
_T_FP_UNIT = 0xA210          # FocalPlaneResolutionUnit: 2 inch, 3 cm, 4 mm, 5 um
_T_EXIF_W = 0xA002           # PixelXDimension
_T_EXIF_H = 0xA003           # PixelYDimension
_UNIT_MM = {1: 25.4, 2: 25.4, 3: 10.0, 4: 1.0, 5: 1e-3}


def exif_focal_px(path: str, width: int | None = None, height: int | None = None, *,
                  sensor_width_mm: float | None = None) -> tuple[float, str] | None:
    """The focal length in pixels from a photo's EXIF, and where it came from; None if absent.

    In order: FocalLengthIn35mmFilm (converted with the frame diagonal); FocalLength with the sensor
    size (FocalPlaneX/YResolution, or `sensor_width_mm` when given). `width`/`height` are the size
    of the (upright) image the focal is for; by default the image's own.
    """
    from .projection import focal_from_35mm

    Image, _ = _pil()
    try:
        with Image.open(path) as im:
            exif = im.getexif()
            raw_w, raw_h = im.size
            size0 = im.size
            orientation = exif.get(0x0112, 1) if exif else 1
    except Exception:
        return None
    if not exif:
        return None
    sub = {}
    try:
        sub = dict(exif.get_ifd(_EXIF_IFD))
    except Exception:
        pass
    tags = {**dict(exif), **sub}
    if orientation in (5, 6, 7, 8):
        raw_w, raw_h = raw_h, raw_w  # the upright image
    w = int(width or raw_w)
    h = int(height or raw_h)

    def num(tag):
        v = tags.get(tag)
        if v is None:
            return None
        try:
            v = float(v)
        except (TypeError, ValueError, ZeroDivisionError):
            return None
        return v if math.isfinite(v) and v > 0 else None

    f35 = num(_T_FOCAL35)
    if f35:
        return focal_from_35mm(f35, h, w), f"EXIF FocalLengthIn35mmFilm = {f35:g} mm"
    fmm = num(_T_FOCAL)
    if not fmm:
        return None
    if sensor_width_mm:
        # The sensor's long side spans the image's long side.
        return fmm * max(w, h) / float(sensor_width_mm), (
            f"EXIF FocalLength = {fmm:g} mm with a {sensor_width_mm:g} mm sensor")
    xres, yres = num(_T_FPX_RES), num(_T_FPY_RES)
    unit = int(tags.get(_T_FP_UNIT, 2) or 2)
    if xres and unit in _UNIT_MM:
        # Resolution is pixels per unit on the sensor, at the EXIF's pixel dimensions.
        exif_w = num(_T_EXIF_W) or float(size0[0])
        exif_h = num(_T_EXIF_H) or float(size0[1])
        px_per_mm = xres / _UNIT_MM[unit]
        f_px_exif = fmm * px_per_mm  # at the EXIF's own size, long-side-to-long-side
        scale = max(w, h) / max(exif_w, exif_h)
        return f_px_exif * scale, (f"EXIF FocalLength = {fmm:g} mm with focal-plane resolution "
                                   f"{xres:g}/{'in' if unit == 2 else 'unit'}")
    return None


class ImageSequence:
    """Frames from a folder of images, a glob pattern (`frames/*.png`) or a printf pattern
    (`frames/%04d.png`), in sorted (natural) order."""

    def __init__(self, spec: str):
        self.spec = os.fspath(spec)
        if os.path.isdir(self.spec):
            paths = [os.path.join(self.spec, n) for n in os.listdir(self.spec)
                     if is_image_path(n) and not n.startswith(".")]
        elif re.search(r"%0?\d*d", self.spec):
            d, base = os.path.split(self.spec)
            head, tail = re.split(r"%0?\d*d", base, maxsplit=1)
            rx = re.compile(re.escape(head) + r"\d+" + re.escape(tail) + "$")
            folder = d or "."
            names = os.listdir(folder) if os.path.isdir(folder) else []
            paths = [os.path.join(d, n) for n in names if rx.match(n)]
        else:
            paths = glob.glob(self.spec)
        paths = [p for p in paths if is_image_path(p)]
        if not paths:
            raise VideoError(f"cannot read {self.spec}: no images found")
        self.paths = sorted(paths, key=_natural_key)
        first = read_image(self.paths[0])
        self.height, self.width = first.shape[:2]

    def __len__(self) -> int:
        return len(self.paths)

    def __iter__(self) -> Iterator[np.ndarray]:
        for p in self.paths:
            img = read_image(p)
            if img.shape[:2] != (self.height, self.width):
                raise VideoError(f"{p} is {img.shape[1]}x{img.shape[0]}, the sequence is "
                                 f"{self.width}x{self.height}")
            yield img


def _natural_key(s: str) -> list:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", s)]


def is_image_sequence(spec: str) -> bool:
    s = os.fspath(spec)
    return os.path.isdir(s) or any(ch in s for ch in "*?[") or bool(re.search(r"%0?\d*d", s))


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


def read_video(path: str, *, upright: bool = False) -> np.ndarray:
    """Convenience: decode a whole (small) video into an (N, H, W, 3) uint8 array."""
    with VideoReader(path, upright=upright) as r:
        frames = list(r)
    if not frames:
        raise VideoError(f"{path} has no decodable frames")
    return np.stack(frames)
