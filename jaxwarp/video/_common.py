"""What every video module shares: the errors and warnings, the PyAV import and the extensions."""

from __future__ import annotations

__all__ = [
    "VideoError",
    "TruncatedVideoError",
    "VideoWarning",
    "IMAGE_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "set_codec_threads",
    "codec_threads",
]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
VIDEO_EXTENSIONS = (".mp4", ".mov", ".m4v", ".mkv", ".avi", ".webm")

_CODEC_THREADS: list = [None]


def set_codec_threads(n: int | None) -> None:
    """The decoder and encoder threads of the readers and writers this process opens from now
    on where they are not given `threads` (None: FFmpeg's choice, about one per core). A batch
    worker with one core of its own sets 1: the codecs' frame threads would otherwise fight the
    other workers for the cores and spend more CPU on the same frames."""
    if n is not None and (isinstance(n, bool) or int(n) < 1):
        raise ValueError(f"codec threads must be >= 1 or None, got {n!r}")
    _CODEC_THREADS[0] = None if n is None else int(n)


def codec_threads(threads: int | None) -> int | None:
    """`threads` where given, else the process's default (`set_codec_threads`)."""
    return _CODEC_THREADS[0] if threads is None else int(threads)


class VideoError(Exception):
    """A video or image could not be read or written; the message is one line for the user."""


class TruncatedVideoError(VideoError):
    """A video stream ended before the frame count its container declares.

    Attributes:
        path: the file.
        decoded: frames decoded before the stream ended.
        declared: frames the container's index (or a count of its packets) declares.
    """

    def __init__(self, path: str, decoded: int, declared: int):
        self.path, self.decoded, self.declared = path, int(decoded), int(declared)
        super().__init__(
            f"{path} ends early: decoded {self.decoded} of the {self.declared} frames its container "
            f"declares (the file is truncated or damaged); allow a truncated input "
            f"(allow_truncated=True, --allow-truncated) to keep the {self.decoded} frames")


class VideoWarning(UserWarning):
    """Something about a video the user should know, that does not stop the run (a truncated
    input that was allowed, a bit depth the encoder cannot keep)."""


def _av():
    try:
        import av  # noqa: WPS433
    except ImportError as exc:  # pragma: no cover - av is a hard dependency
        raise VideoError("PyAV is not installed: pip install av") from exc
    av.logging.set_level(av.logging.ERROR)
    return av


def _one_line(exc: BaseException) -> str:
    """An exception's message on one line (the name of its type when it has none); for an
    `OSError` (PyAV's errors are ones) its reason alone, as the caller names the file."""
    if isinstance(exc, OSError) and exc.strerror:
        return " ".join(str(exc.strerror).split())
    return " ".join(str(exc).split()) or type(exc).__name__
