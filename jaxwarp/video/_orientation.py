"""Orientation: frames between storage and display orientation (the stream's display matrix).

Video frames are decoded in *storage* orientation; the display rotation of the stream is reported
as `VideoInfo.rotation` (degrees counter-clockwise, as FFmpeg reports it, one of 0, 90, 180, -90).
"""

from __future__ import annotations

import numpy as np

__all__ = ["upright", "to_storage", "normalise_rotation"]


def normalise_rotation(deg: float) -> int:
    """The nearest quarter turn of `deg` degrees, as 0, 90, 180 or -90."""
    k = int(round(float(deg) / 90.0)) % 4
    return {0: 0, 1: 90, 2: 180, 3: -90}[k]


def upright(frame: np.ndarray, rotation: int) -> np.ndarray:
    """Turn a frame from storage to display orientation (rotation in degrees CCW)."""
    k = int(round(rotation / 90.0)) % 4
    return np.ascontiguousarray(np.rot90(frame, k=k)) if k else frame


def to_storage(frame: np.ndarray, rotation: int) -> np.ndarray:
    """Inverse of `upright`."""
    k = int(round(rotation / 90.0)) % 4
    return np.ascontiguousarray(np.rot90(frame, k=-k)) if k else frame
