"""Argument checks of the public API: every bad input gets an error that names the argument.

Shared by `correct_video`, `correct_image` and `Corrector`; numpy only (nothing here imports JAX).
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from jaxtyping import Bool, Float, UInt8

__all__ = ["check_frames", "check_frame", "check_focal", "check_focals", "check_mask",
           "check_lines", "check_count", "check_window", "check_overrides", "check_strength"]


def check_frames(frames) -> UInt8[np.ndarray, "N H W 3"]:
    """Frames as an (N, H, W, 3) uint8 array, or a clear error."""
    if isinstance(frames, np.ndarray):
        arr = frames
    else:
        try:
            seq = list(frames)
        except TypeError:
            raise TypeError(f"frames must be an (N, H, W, 3) uint8 array or a sequence of "
                            f"(H, W, 3) uint8 frames, got {type(frames).__name__}") from None
        if not seq:
            raise ValueError("frames is empty: need at least one frame")
        shapes = {np.shape(f) for f in seq}
        if len(shapes) != 1:
            raise ValueError(f"all frames must have the same shape, got {sorted(shapes)}")
        arr = np.stack([np.asarray(f) for f in seq])
    if arr.ndim != 4 or arr.shape[-1] != 3:
        raise ValueError(f"frames must be (N, H, W, 3) RGB, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError("frames is empty: need at least one frame (N = 0)")
    if arr.dtype != np.uint8:
        raise TypeError(f"frames must be uint8, got {arr.dtype}")
    if arr.shape[1] < 2 or arr.shape[2] < 2:
        raise ValueError(f"frames must be at least 2x2 pixels, got {arr.shape[2]}x{arr.shape[1]}")
    return arr


def check_frame(frame, index: int, size: tuple[int, int] | None = None
                ) -> UInt8[np.ndarray, "H W 3"]:
    """One (H, W, 3) uint8 frame; `size` (H, W), when given, is the size it must have."""
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        raise ValueError(f"frame {index} must be (H, W, 3) RGB, got shape {arr.shape}")
    if arr.dtype != np.uint8:
        raise TypeError(f"frame {index} must be uint8, got {arr.dtype}")
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise ValueError(f"frame {index} must be at least 2x2 pixels, got "
                         f"{arr.shape[1]}x{arr.shape[0]}")
    if size is not None and arr.shape[:2] != tuple(size):
        raise ValueError(f"frame {index} is {arr.shape[1]}x{arr.shape[0]}, the frames before it "
                         f"{size[1]}x{size[0]}: a video's frames have one size (reset() starts "
                         f"a new video)")
    return arr


def _focal_value(v, where: str) -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.number)):
        raise TypeError(f"focal must be a number of pixels{where}, got {v!r}")
    f = float(v)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"focal must be finite and > 0 pixels{where}, got {v!r}")
    return f


def check_focal(focal, where: str = "") -> float:
    """One focal length in px: a real number, finite and > 0 (not None, a string or a bool)."""
    if isinstance(focal, np.ndarray) and focal.ndim == 0:
        focal = focal[()]
    return _focal_value(focal, where)


def check_focals(focal, n: int) -> Float[np.ndarray, " N"]:
    """Focal as N floats > 0, from one number or N of them (zoom)."""
    if isinstance(focal, (str, bytes)) or focal is None:
        raise TypeError(f"focal must be a number of pixels or {n} of them (one per frame), got "
                        f"{focal!r}")
    if np.ndim(focal) == 0:
        return np.full(n, check_focal(focal))
    seq = list(np.asarray(focal, dtype=object).reshape(-1)) if np.ndim(focal) == 1 else None
    if seq is None or len(seq) != n:
        raise ValueError(f"focal must be one float or {n} floats (one per frame), got shape "
                         f"{np.shape(focal)}")
    return np.array([_focal_value(v, f" (frame {i})") for i, v in enumerate(seq)])


def check_count(name: str, value, n: int):
    """A per-frame argument (faces, masks, lines): None, or one entry per frame."""
    if value is None:
        return None
    try:
        count = len(value)
    except TypeError:
        raise TypeError(f"{name} must have one entry per frame, got {type(value).__name__}"
                        ) from None
    if count != n:
        raise ValueError(f"{name} must have one entry per frame: {n} frames, got {count}")
    return value


def check_mask(mask, height: int, width: int, name: str = "mask") -> Bool[np.ndarray, "H W"]:
    """A subject mask as (H, W) bool: bool, or finite numbers (nonzero is the subject)."""
    try:
        m = np.asarray(mask)
    except ValueError as exc:
        raise ValueError(f"{name} must be an (H, W) array, got a ragged list") from exc
    if m.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be bool or numbers (nonzero: the subject), got dtype "
                        f"{m.dtype}")
    if m.shape != (height, width):
        raise ValueError(f"{name} must be (H, W) = {(height, width)}, got {m.shape}")
    if m.dtype.kind == "f" and not np.all(np.isfinite(m)):
        raise ValueError(f"{name} has NaN or infinite values; give bool or finite numbers")
    return m.astype(bool)


def check_lines(segments, where: str = "") -> Float[np.ndarray, "L 4"]:
    """Line segments as an (L, 4) float64 array of x0, y0, x1, y1 (None or empty: no lines)."""
    if segments is None:
        return np.zeros((0, 4))
    try:
        a = np.asarray(segments, dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"lines{where} must be (L, 4) segments x0, y0, x1, y1 of numbers, got "
                         f"a ragged or non-numeric list ({exc})") from None
    if a.size == 0:
        return np.zeros((0, 4))
    if a.ndim != 2 or a.shape[-1] != 4:
        raise ValueError(f"lines{where} must be (L, 4) segments x0, y0, x1, y1, got shape "
                         f"{a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"lines{where} have non-finite coordinates")
    return a


def _whole(name: str, v, minimum: int) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.number)):
        raise TypeError(f"{name} must be an integer >= {minimum}, got {v!r}")
    if not math.isfinite(float(v)) or int(v) != v or v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    return int(v)


def check_window(past, lookahead, stride) -> tuple[int, int, int]:
    """`past`, `lookahead` >= 0 and `stride` >= 1 as integers (stride's upper bound depends on the
    mode: `jaxwarp.solve.check_stride`)."""
    return _whole("past", past, 0), _whole("lookahead", lookahead, 0), _whole("stride", stride, 1)


def check_overrides(overrides: dict) -> dict:
    """`Config` overrides other than the frame size, which comes from the frames."""
    fixed = sorted({"height", "width"} & set(overrides))
    if fixed:
        raise ValueError(f"{' and '.join(fixed)} cannot be overridden: the frame size comes from "
                         f"the frames (resize them instead)")
    return dict(overrides)


def check_strength(strength) -> float:
    """The correction's strength, 0 (none) to 1 (full)."""
    if isinstance(strength, (bool, np.bool_)) or not isinstance(strength, (numbers.Real,
                                                                          np.number)):
        raise TypeError(f"strength must be a number from 0 to 1, got {strength!r}")
    s = float(strength)
    if not (0.0 <= s <= 1.0):
        raise ValueError(f"strength must be from 0 to 1, got {strength!r}")
    return s
