"""Frame checks, the grey frames the face and line trackers share, and forward-backward LK."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = ["as_rgb", "FlowFrame", "lk_forward_backward", "LK_WINDOW", "LK_LEVELS"]

LK_WINDOW = (15, 15)
LK_LEVELS = 3


def as_rgb(frame: np.ndarray) -> np.ndarray:
    """Check a frame and return it as a contiguous RGB uint8 (H, W, 3) array.

    Grey (H, W) or (H, W, 1) and RGBA (H, W, 4) frames are converted; anything else raises
    ``ValueError``. Frames are RGB at the API; BGR appears only inside OpenCV calls.
    """
    a = np.asarray(frame)
    if a.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 RGB, got dtype {a.dtype}")
    if a.ndim == 2:
        a = cv2.cvtColor(a, cv2.COLOR_GRAY2RGB)
    elif a.ndim == 3 and a.shape[2] == 1:
        a = cv2.cvtColor(a[:, :, 0], cv2.COLOR_GRAY2RGB)
    elif a.ndim == 3 and a.shape[2] == 4:
        a = cv2.cvtColor(a, cv2.COLOR_RGBA2RGB)
    elif not (a.ndim == 3 and a.shape[2] == 3):
        raise ValueError(f"frames must be (H, W, 3) RGB, got shape {a.shape}")
    if a.shape[0] < 2 or a.shape[1] < 2:
        raise ValueError(f"frames must be at least 2x2 pixels, got shape {a.shape}")
    return np.ascontiguousarray(a)


@dataclass
class FlowFrame:
    """One frame's grey image, converted once and shared by the face and line trackers.

    ``small`` is the grey image downscaled by an integer factor (area averaging, OpenCV's fast
    path) so its longer side is about ``side``; Lucas-Kanade and LSD run on it. ``scale`` is
    small / full size.
    """

    gray: np.ndarray
    side: int = 640
    _small: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_rgb(cls, rgb: np.ndarray, side: int = 640) -> FlowFrame:
        """The grey image of an RGB frame."""
        return cls(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), side)

    @property
    def shape(self) -> tuple[int, int]:
        return self.gray.shape[:2]

    @property
    def factor(self) -> int:
        """The integer downscaling factor from the frame to ``small``."""
        return max(1, int(round(max(self.shape) / max(self.side, 1))))

    @property
    def small_size(self) -> tuple[int, int]:
        """(height, width) of ``small``."""
        height, width = self.shape
        f = self.factor
        return max(1, height // f), max(1, width // f)

    @property
    def scale(self) -> tuple[float, float]:
        """(sx, sy): small-image pixels per frame pixel."""
        (h, w), (height, width) = self.small_size, self.shape
        return w / width, h / height

    @property
    def small(self) -> np.ndarray:
        if self._small is None:
            h, w = self.small_size
            self._small = self.gray if (h, w) == self.shape else cv2.resize(
                self.gray, (w, h), interpolation=cv2.INTER_AREA)
        return self._small


def lk_forward_backward(prev: FlowFrame, cur: FlowFrame, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Track frame points (N, 2) from ``prev`` to ``cur`` and back with pyramidal LK.

    LK runs on the frames' ``small`` images; points and errors are in frame pixels, in jaxwarp's
    convention (pixel (i, j) covers [j, j+1) x [i, i+1)); OpenCV puts pixel centres at integers,
    hence the half-pixel shifts. Returns the tracked points (N, 2) and each point's
    forward-backward error in frame pixels (inf where LK failed either way).
    """
    pts = np.asarray(pts, np.float32).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    if prev.small_size != cur.small_size:
        raise ValueError("frames of different sizes")
    sc = np.asarray(cur.scale, np.float32)
    p0 = (pts * sc - np.float32(0.5)).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03)
    fwd, st1, _ = cv2.calcOpticalFlowPyrLK(prev.small, cur.small, p0, None, winSize=LK_WINDOW,
                                           maxLevel=LK_LEVELS, criteria=crit)
    bwd, st2, _ = cv2.calcOpticalFlowPyrLK(cur.small, prev.small, fwd, None, winSize=LK_WINDOW,
                                           maxLevel=LK_LEVELS, criteria=crit)
    err = np.linalg.norm(((bwd - p0).reshape(-1, 2)) / sc, axis=1)
    ok = (st1.ravel() == 1) & (st2.ravel() == 1) & np.isfinite(err)
    err = np.where(ok, err, np.inf).astype(np.float32)
    return (fwd.reshape(-1, 2) + np.float32(0.5)) / sc, err
