"""Line segments split at the quads of the source grid, written with bilinear coefficients.

For Eq. single_line_term: a segment l crossing quad q between points p_a and p_b is
e_{l,q} = p_b - p_a = Q_q k_{l,q} with Q_q = [v_0, v_1, v_2, v_3] the quad's corners and
k_{l,q} = k_b - k_a the difference of the two points' bilinear coordinates. Corners are ordered
0: (r, c), 1: (r, c+1), 2: (r+1, c), 3: (r+1, c+1).
"""

from __future__ import annotations

import numpy as np

__all__ = ["split_segments", "bilinear_weights", "clip_segment"]


def bilinear_weights(s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Bilinear coordinates (..., 4) of local position (s, t) in [0, 1]^2 of a quad."""
    return np.stack([(1 - s) * (1 - t), s * (1 - t), (1 - s) * t, s * t], axis=-1)


def clip_segment(seg, width: float, height: float):
    """Liang-Barsky clip of a segment (x0, y0, x1, y1) to [0, W] x [0, H]; None when nothing is
    left (or only a point)."""
    x0, y0, x1, y1 = (float(v) for v in seg)
    dx, dy = x1 - x0, y1 - y0
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, x0), (dx, width - x0), (-dy, y0), (dy, height - y0)):
        if p == 0:
            if q < 0:
                return None
            continue
        r = q / p
        if p < 0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
    if t1 - t0 <= 1e-12:
        return None
    return (x0 + t0 * dx, y0 + t0 * dy, x0 + t1 * dx, y0 + t1 * dy)


def _clip_many(seg: np.ndarray, width: float, height: float):
    """Vectorised Liang-Barsky: parameters (t0, t1) of every segment's part inside the frame."""
    p0, d = seg[:, :2], seg[:, 2:] - seg[:, :2]
    t0 = np.zeros(len(seg))
    t1 = np.ones(len(seg))
    inside = np.ones(len(seg), bool)
    for p, q in ((-d[:, 0], p0[:, 0]), (d[:, 0], width - p0[:, 0]),
                 (-d[:, 1], p0[:, 1]), (d[:, 1], height - p0[:, 1])):
        zero = p == 0
        inside &= ~(zero & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(zero, 0.0, q / np.where(zero, 1.0, p))
        t0 = np.where(~zero & (p < 0), np.maximum(t0, r), t0)
        t1 = np.where(~zero & (p > 0), np.minimum(t1, r), t1)
    return t0, t1, inside & (t1 - t0 > 1e-12)


def split_segments(segments: np.ndarray, height: int, width: int, rows: int, cols: int,
                   min_length: float = 1e-6, *, midpoints: bool = False):
    """Split segments (L, 4) `x0, y0, x1, y1` at the grid's quads.

    Returns `(quad, coef, normal)`: quad (S, 2) int (r, c) of each piece's quad, coef (S, 4) the
    bilinear coefficient differences k_{l,q}, normal (S, 2) the unit normal of the whole input
    segment (the direction of l_hat, turned by 90 degrees); with `midpoints` also mid (S, 2), the
    midpoint (p_a + p_b) / 2 of each piece in px. Pieces shorter than `min_length` px are
    dropped. Segments are clipped to the frame first. Vectorised over segments and pieces.
    """
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    bad = ~np.all(np.isfinite(seg), axis=1)
    if np.any(bad):
        raise ValueError(f"line segment has non-finite coordinates: {tuple(seg[bad][0])}")
    empty = (np.zeros((0, 2), np.int32), np.zeros((0, 4)), np.zeros((0, 2))) + (
        (np.zeros((0, 2)),) if midpoints else ())
    if not len(seg):
        return empty
    hx, hy = width / (cols - 1), height / (rows - 1)
    t0, t1, keep = _clip_many(seg, width, height)
    p0, d0 = seg[:, :2], seg[:, 2:] - seg[:, :2]
    a = p0 + t0[:, None] * d0
    d = (t1 - t0)[:, None] * d0
    length = np.hypot(d[:, 0], d[:, 1])
    keep &= length >= min_length
    a, d, length = a[keep], d[keep], length[keep]
    if not len(a):
        return empty
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1) / length[:, None]
    # parameters where the segment crosses the grid's vertical and horizontal lines
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = (np.arange(cols) * hx - a[:, :1]) / d[:, :1]
        ty = (np.arange(rows) * hy - a[:, 1:]) / d[:, 1:]
    ts = np.concatenate([np.zeros((len(a), 1)), tx, ty, np.ones((len(a), 1))], axis=1)
    ts = np.sort(np.clip(np.nan_to_num(ts, nan=1.0, posinf=1.0, neginf=1.0), 0.0, 1.0), axis=1)
    ta, tb = ts[:, :-1], ts[:, 1:]
    piece = (tb - ta) * length[:, None] >= min_length
    li, pj = np.nonzero(piece)  # segment-major order, pieces along each segment
    ta, tb = ta[li, pj], tb[li, pj]
    aa, dd = a[li], d[li]
    mid = aa + (0.5 * (ta + tb))[:, None] * dd
    c = np.clip(np.floor(mid[:, 0] / hx), 0, cols - 2).astype(np.int32)
    r = np.clip(np.floor(mid[:, 1] / hy), 0, rows - 2).astype(np.int32)
    pa = aa + ta[:, None] * dd
    pb = aa + tb[:, None] * dd
    wa = bilinear_weights(pa[:, 0] / hx - c, pa[:, 1] / hy - r)
    wb = bilinear_weights(pb[:, 0] / hx - c, pb[:, 1] / hy - r)
    out = np.stack([r, c], axis=1), wb - wa, normal[li]
    return out + (mid,) if midpoints else out
