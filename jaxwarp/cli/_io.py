"""Where `jaxwarp correct` reads frames from and writes them to: a video or an image sequence in,
a video or an image folder out, and the optional side-by-side video."""

from __future__ import annotations

import os
import tempfile
from typing import Iterator, NamedTuple

import numpy as np

from .. import video as V
from ._common import CLIError

__all__ = ["VideoSource", "SequenceSource", "open_source", "Sink", "check_paths", "Meta"]


class Meta(NamedTuple):
    """What the command line passes along with a frame: its `pts` and the decoded `original`
    (before undistortion; only kept when a side-by-side is written)."""

    pts: int | None
    original: np.ndarray | None


class VideoSource:
    """A video file, decoded upright (display orientation), one frame at a time."""

    def __init__(self, path: str, *, allow_truncated: bool = False):
        self.path = path
        self.info = V.probe(path)
        self.width, self.height = self.info.display_size
        self.n = self.info.frame_count
        self.fps = self.info.fps
        self.allow_truncated = bool(allow_truncated)

    def frames(self) -> Iterator[tuple[np.ndarray, int | None]]:
        reader = V.VideoReader(self.path, upright=True, info=self.info,
                               allow_truncated=self.allow_truncated)
        for fr in reader.frames():
            yield fr.image, fr.pts


class SequenceSource:
    """An image sequence (folder, glob or %04d pattern) at --fps."""

    def __init__(self, spec: str, fps: float):
        self.seq = V.ImageSequence(spec)
        self.path = spec
        self.info = None
        self.width, self.height = self.seq.width, self.seq.height
        self.n = len(self.seq)
        self.fps = fps

    def frames(self) -> Iterator[tuple[np.ndarray, None]]:
        for img in self.seq:
            yield img, None


def open_source(args) -> VideoSource | SequenceSource:
    """IN of `jaxwarp correct` (not a photo)."""
    if V.is_image_sequence(args.input):
        return SequenceSource(args.input, args.fps)
    if V.is_image_path(args.output):
        raise CLIError("a video's output must be a video file (.mp4, .mov, .mkv)")
    src = VideoSource(args.input, allow_truncated=getattr(args, "allow_truncated", False))
    if src.info.frame_count == 0:
        raise CLIError(f"{args.input} has no video frames")
    return src


def check_paths(inp: str, out: str) -> None:
    """OUT is not IN, and its folder exists and can be written."""
    a, b = os.path.abspath(inp), os.path.abspath(out)
    if a == b or (os.path.exists(out) and os.path.exists(inp) and os.path.samefile(inp, out)):
        raise CLIError(f"the output {out} is the input; choose another output path")
    parent = os.path.dirname(b)
    if not os.path.isdir(parent):
        raise CLIError(f"cannot write {out}: folder {parent} does not exist")
    try:  # a file made and removed there: the one test that works for every kind of folder
        fd, probe = tempfile.mkstemp(prefix=".jaxwarp-write-test-", dir=parent)
        os.close(fd)
        os.remove(probe)
    except OSError as exc:
        raise CLIError(f"cannot write {out}: folder {parent} is not writable "
                       f"({exc.strerror or exc})") from None


class Sink:
    """OUT (video or image folder) plus the optional side-by-side video (input | output, with
    the labels and divider of `jaxwarp.debug.comparison_pair`)."""

    def __init__(self, out: str, src, args):
        from ..debug import SBS_GAP

        self.video = self.sbs = self.dir = self.names = None
        self.sbs_path = None
        self.method = args.method
        kw = dict(codec=args.codec, crf=args.crf, preset=args.x264_preset)
        w, h = src.width, src.height
        if src.info is not None:
            kw_src = dict(source=src.info, upright=True, copy_audio=not args.no_audio)
        else:
            kw_src = dict(fps=src.fps)
        ext = os.path.splitext(out)[1].lower()
        if src.info is not None or ext in V.VIDEO_EXTENSIONS:
            if ext not in V.VIDEO_EXTENSIONS:
                raise CLIError(f"cannot write {out}: the output of a video must be a video file "
                               f"({', '.join(V.VIDEO_EXTENSIONS)})")
            self.video = V.VideoWriter(out, w, h, **kw, **kw_src)
        else:
            if V.is_image_path(out):
                raise CLIError(f"cannot write {out}: an image sequence goes to a folder or a "
                               f"video file")
            os.makedirs(out, exist_ok=True)
            self.dir = out
            self.names = [os.path.splitext(os.path.basename(p))[0] + ".png"
                          for p in src.seq.paths]
        sbs = args.side_by_side
        if sbs is None:
            return
        try:
            if sbs == "":
                base, ext = os.path.splitext(out if self.video is not None else out.rstrip("/"))
                sbs = base + "_side_by_side" + (ext if self.video is not None else ".mp4")
            if os.path.abspath(sbs) in (os.path.abspath(src.path), os.path.abspath(out)):
                raise CLIError("--side-by-side path must differ from the input and the output")
            self.sbs = V.VideoWriter(sbs, 2 * w + SBS_GAP, h, **kw, **kw_src)
            self.sbs_path = sbs
        except BaseException:
            self.abort()
            raise

    @property
    def wants_originals(self) -> bool:
        return self.sbs is not None

    def write(self, rec) -> None:
        """One `jaxwarp.Corrected` record, whose meta is a `Meta`."""
        meta = rec.info.meta
        if self.video is not None:
            self.video.write(rec.frame, meta.pts)
        else:
            V.write_image(os.path.join(self.dir, self.names[rec.index]), rec.frame)
        if self.sbs is not None:
            from ..debug import comparison_pair

            self.sbs.write(comparison_pair(meta.original, rec.frame, self.method), meta.pts)

    def close(self) -> None:
        if self.video is not None:
            self.video.close()
        if self.sbs is not None:
            self.sbs.close()

    def abort(self) -> None:
        for w in (self.video, self.sbs):
            if w is not None:
                w.abort()
