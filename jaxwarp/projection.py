"""Projections: the uniform source grid, the stereographic target mesh and focal conversions.

Coordinates follow one convention everywhere in jaxwarp: x right, y down, the image spans
[0, W] x [0, H] and pixel (i, j) covers [j, j+1) x [i, i+1). The optical centre is (W/2, H/2).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "uniform_grid",
    "stereographic_mesh",
    "stereographic_points",
    "focal_from_fov",
    "focal_from_35mm",
    "fov_from_focal",
]


def uniform_grid(height: int, width: int, rows: int, cols: int) -> np.ndarray:
    """The uniform source grid, (rows, cols, 2): vertex (r, c) at (c*W/(cols-1), r*H/(rows-1))."""
    if rows < 2 or cols < 2:
        raise ValueError(f"a mesh needs at least 2 rows and 2 cols, got {rows}x{cols}")
    xs = np.arange(cols, dtype=np.float64) * (width / (cols - 1))
    ys = np.arange(rows, dtype=np.float64) * (height / (rows - 1))
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx, gy], axis=-1)


def _stereo_r0(height: int, width: int, focal: float) -> float:
    """r0 = d / (2 tan(0.5 atan(d / 2f))), d = min(W, H): makes r_u = r_p at r_p = d/2."""
    d = float(min(width, height))
    return d / (2.0 * math.tan(0.5 * math.atan(d / (2.0 * focal))))


def stereographic_points(points: np.ndarray, height: int, width: int, focal: float) -> np.ndarray:
    """Map perspective image points (..., 2) to the stereographic projection (Eq. stereo).

    r_u = r0 tan(0.5 atan(r_p / f)), with r_p the distance to the optical centre (W/2, H/2) and r0
    chosen so that r_u = r_p at r_p = min(W, H)/2. The direction from the centre is kept.
    """
    if not (np.isfinite(focal) and focal > 0):
        raise ValueError(f"focal must be a finite positive number of pixels, got {focal!r}")
    p = np.asarray(points, dtype=np.float64)
    centre = np.array([width / 2.0, height / 2.0])
    rel = p - centre
    r_p = np.sqrt(np.sum(rel * rel, axis=-1))
    r0 = _stereo_r0(height, width, focal)
    r_u = r0 * np.tan(0.5 * np.arctan(r_p / focal))
    # At the centre the ratio tends to r0 / (2 f).
    safe = np.where(r_p > 1e-12, r_p, 1.0)
    ratio = np.where(r_p > 1e-12, r_u / safe, r0 / (2.0 * focal))
    return centre + rel * ratio[..., None]


def stereographic_mesh(grid: np.ndarray, height: int, width: int, focal: float) -> np.ndarray:
    """The stereographic projection mesh M_u of a source grid (rows, cols, 2) (Eq. stereo)."""
    return stereographic_points(grid, height, width, focal)


def focal_from_fov(fov_deg: float, height: int, width: int) -> float:
    """Focal length in pixels from the diagonal field of view in degrees."""
    if not (0 < fov_deg < 180):
        raise ValueError(f"diagonal FOV must be in (0, 180) degrees, got {fov_deg!r}")
    half_diag = 0.5 * math.hypot(width, height)
    return half_diag / math.tan(math.radians(fov_deg) / 2.0)


def fov_from_focal(focal: float, height: int, width: int) -> float:
    """Diagonal field of view in degrees from a focal length in pixels."""
    half_diag = 0.5 * math.hypot(width, height)
    return math.degrees(2.0 * math.atan(half_diag / focal))


def focal_from_35mm(focal_35mm: float, height: int, width: int) -> float:
    """Focal length in pixels from the 35 mm-equivalent focal length (full-frame diagonal 43.27 mm)."""
    if not (focal_35mm > 0):
        raise ValueError(f"35 mm focal length must be positive, got {focal_35mm!r}")
    return focal_35mm * math.hypot(width, height) / math.hypot(36.0, 24.0)
