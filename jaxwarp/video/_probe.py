"""Metadata: what a video file holds (`probe`, `VideoInfo`), its exact frame count and the focal
length some cameras tag it with."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from fractions import Fraction

from ._common import VideoError, _av, _one_line
from ._orientation import normalise_rotation

__all__ = ["VideoInfo", "probe", "count_frames", "metadata_focal_35mm", "pix_fmt_bits"]


def pix_fmt_bits(pix_fmt: str | None) -> int:
    """Bits per component of an FFmpeg pixel format (8 when unknown)."""
    if not pix_fmt:
        return 8
    try:
        return max(int(c.bits) for c in _av().VideoFormat(pix_fmt).components)
    except Exception:
        return 8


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
        frames_declared: the frame count in the container's index (the mp4/mov sample table),
            kept as declared when the packets were counted too; None where there is no index.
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
    frames_declared: int | None = None

    @property
    def has_audio(self) -> bool:
        return self.audio_codec is not None

    @property
    def display_size(self) -> tuple[int, int]:
        """(width, height) after the display rotation."""
        if self.rotation % 180 != 0:
            return self.height, self.width
        return self.width, self.height

    @property
    def frames_expected(self) -> int | None:
        """The frames a reader must decode for the stream to be whole; None when unknown (the
        count is only estimated)."""
        counts = [self.frames_declared or 0, self.frame_count if self.frame_count_exact else 0]
        return max(counts) or None

    @property
    def bit_depth(self) -> int:
        """Bits per colour component of the stream (8, or 10 / 12 for high-bit-depth video)."""
        return pix_fmt_bits(self.pix_fmt)


def open_input(path: str):
    """Open a media file for reading, with one-line `VideoError`s."""
    av = _av()
    if not os.path.exists(path):
        raise VideoError(f"cannot read {path}: no such file")
    if os.path.isdir(path):
        raise VideoError(f"cannot read {path}: it is a directory, not a video")
    try:
        return av.open(path, "r")
    except Exception as exc:  # av.error.* subclasses
        raise VideoError(f"cannot read {path}: {_one_line(exc)}") from exc


def video_stream(container, path: str):
    """The first video stream of an open container (`VideoError` when there is none)."""
    if not container.streams.video:
        container.close()
        raise VideoError(f"{path} has no video stream")
    return container.streams.video[0]


def stream_seconds(stream, fallback: float | None = None) -> float | None:
    if stream.duration is not None and stream.time_base is not None:
        return float(stream.duration * stream.time_base)
    return fallback


def _rotation_of(container, stream) -> int:
    """Display rotation (degrees CCW) from the first decoded frame's display matrix."""
    try:
        for frame in container.decode(stream):
            return normalise_rotation(frame.rotation or 0)
    except Exception:
        return 0
    return 0


def count_frames(path: str) -> int:
    """Count the video frames exactly by demuxing (no decoding): fast, reads the whole file."""
    c = open_input(path)
    try:
        s = video_stream(c, path)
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
    c = open_input(path)
    try:
        s = video_stream(c, path)
        cc = s.codec_context
        fps = s.average_rate or s.guessed_rate or s.base_rate or Fraction(30, 1)
        fps = Fraction(fps)
        tb = Fraction(s.time_base) if s.time_base is not None else Fraction(1, 90000)
        cont_dur = float(c.duration) / 1e6 if c.duration else None
        duration = stream_seconds(s, cont_dur) or 0.0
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
            frames_declared=frames if exact else None,
        )
        if info.width <= 0 or info.height <= 0:
            raise VideoError(f"cannot read {path}: the video stream has no frame size")
        if audio is not None:
            acc = audio.codec_context
            info.audio_codec = acc.name
            info.audio_rate = int(acc.sample_rate or audio.rate or 0) or None
            info.audio_channels = int(acc.channels) if getattr(acc, "channels", None) else None
            info.audio_duration = stream_seconds(audio)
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
