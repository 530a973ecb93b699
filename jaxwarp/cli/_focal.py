"""Focal length from the command line: --fov, --focal-px, --focal-35mm, per-frame focal files,
EXIF and container metadata."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .. import video as V
from ..projection import focal_from_35mm, focal_from_fov, fov_from_focal
from ._common import CLIError

__all__ = ["read_focal_file", "focal_from_args", "focal_schedule"]


def read_focal_file(path: str, n_frames: int, height: int, width: int,
                    unit: str = "px") -> np.ndarray:
    """Per-frame focal lengths (px) from a text file, for zoom.

    One value per line (frame 0, 1, ...), or `frame value` pairs (comma or space separated);
    `#` starts a comment; a first line naming the unit (`px`, `35mm`, `fov`) overrides `unit`.
    Pairs are interpolated linearly between the frames given (held at the ends); a plain list
    shorter than the video holds its last value.
    """
    try:
        with open(path) as fh:
            text = fh.read()
    except OSError as exc:
        raise CLIError(f"cannot read focal file {path}: {exc.strerror or exc}") from exc
    idx, vals = [], []
    for ln, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [p for p in line.replace(",", " ").replace(";", " ").split() if p]
        low = [p.lower() for p in parts]
        if not idx and not vals and any(p in ("px", "35mm", "fov", "focal_px", "focal_35mm",
                                                "fov_deg", "frame") for p in low):
            for p in low:
                if p in ("px", "focal_px"):
                    unit = "px"
                elif p in ("35mm", "focal_35mm"):
                    unit = "35mm"
                elif p in ("fov", "fov_deg"):
                    unit = "fov"
            continue
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            raise CLIError(f"focal file {path}, line {ln}: not a number: {raw.strip()!r}")
        if len(nums) == 1:
            if idx:
                raise CLIError(f"focal file {path}, line {ln}: mixes 'frame value' pairs and "
                               f"plain values")
            vals.append(nums[0])
        elif len(nums) == 2:
            if vals and not idx:
                raise CLIError(f"focal file {path}, line {ln}: mixes plain values and pairs")
            idx.append(nums[0])
            vals.append(nums[1])
        else:
            raise CLIError(f"focal file {path}, line {ln}: expected 'value' or 'frame value'")
    if not vals:
        raise CLIError(f"focal file {path} has no values")
    conv = {"px": lambda v: v, "35mm": lambda v: focal_from_35mm(v, height, width),
            "fov": lambda v: focal_from_fov(v, height, width)}.get(unit)
    if conv is None:
        raise CLIError(f"unknown focal unit {unit!r}: use px, 35mm or fov")
    try:
        f = np.array([conv(v) for v in vals], dtype=np.float64)
    except ValueError as exc:
        raise CLIError(f"focal file {path}: {exc}") from exc
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise CLIError(f"focal file {path}: focal lengths must be positive")
    n = max(int(n_frames), 1)
    if idx:
        order = np.argsort(idx)
        return np.interp(np.arange(n), np.asarray(idx)[order], f[order])
    out = np.empty(n)
    m = min(n, len(f))
    out[:m] = f[:m]
    out[m:] = f[-1]
    return out


def focal_from_args(args, height: int, width: int, *, exif_source: str | None = None,
                     info: V.VideoInfo | None = None) -> tuple[float | None, str]:
    given = [a for a in ("fov", "focal_px", "focal_35mm") if getattr(args, a, None) is not None]
    if len(given) > 1:
        raise CLIError("give the focal one way only: --fov, --focal-px or --focal-35mm")
    try:
        if args.fov is not None:
            return focal_from_fov(args.fov, height, width), f"--fov {args.fov:g} deg"
        if args.focal_px is not None:
            if not (args.focal_px > 0 and math.isfinite(args.focal_px)):
                raise CLIError(f"--focal-px must be positive, got {args.focal_px:g}")
            return float(args.focal_px), f"--focal-px {args.focal_px:g}"
        if args.focal_35mm is not None:
            return focal_from_35mm(args.focal_35mm, height, width), (
                f"--focal-35mm {args.focal_35mm:g}")
    except ValueError as exc:
        raise CLIError(str(exc)) from exc
    if exif_source is not None:
        got = V.exif_focal_px(exif_source, width, height,
                              sensor_width_mm=getattr(args, "sensor_width_mm", None))
        if got is not None:
            return got
    if info is not None:
        f35 = V.metadata_focal_35mm(info)
        if f35:
            return focal_from_35mm(f35, height, width), f"metadata 35 mm focal {f35:g} mm"
    return None, ""



def focal_schedule(args, src, und) -> tuple[Callable[[int], float], str]:
    """The focal of frame i of a video or image sequence, and where it came from."""
    h, w = src.height, src.width
    if args.focal_file:
        if und is not None:
            raise CLIError("--focal-file and --undistort cannot be combined (the undistortion "
                           "fixes the focal)")
        f = read_focal_file(args.focal_file, max(src.n, 1), h, w, unit=args.focal_file_unit)
        return (lambda i: float(f[min(i, len(f) - 1)])), f"{args.focal_file} (per frame)"
    focal, source = focal_from_args(args, h, w, info=src.info)
    if und is not None and focal is None:
        focal, source = und.focal, "undistortion camera matrix"
    if focal is None:
        raise CLIError(f"no focal length for {args.input}: give --fov, --focal-px, --focal-35mm "
                       f"or --focal-file")
    return (lambda i: focal), (f"{focal:.1f} px ({source}), diagonal FOV "
                               f"{fov_from_focal(focal, h, w):.1f} deg")
