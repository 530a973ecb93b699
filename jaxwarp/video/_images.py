"""Photos: read upright by their EXIF orientation, written atomically with the EXIF kept."""

from __future__ import annotations

import os

import numpy as np

from ._common import IMAGE_EXTENSIONS, VideoError, _one_line
from ._outputs import commit_partial, discard_partial, partial_path

__all__ = ["is_image_path", "read_image", "write_image"]

_PIL_FORMAT = {".jpg": "JPEG", ".jpeg": "JPEG", ".png": "PNG", ".tif": "TIFF", ".tiff": "TIFF",
               ".bmp": "BMP", ".webp": "WEBP"}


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
    """Write an RGB image atomically (a partial file, then a rename; see `partial_path`), with
    the permissions the umask gives. JPEG keeps `exif_from`'s EXIF, with the orientation reset
    (the pixels are written upright)."""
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
        im.save(tmp, format=_PIL_FORMAT[ext], **kwargs)
    except BaseException as exc:
        discard_partial(tmp)
        if isinstance(exc, Exception):
            raise VideoError(f"cannot write {path}: {_one_line(exc)}") from exc
        raise
    commit_partial(tmp, path)
    return path
