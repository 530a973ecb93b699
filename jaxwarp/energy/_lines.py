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


def split_segments(segments: np.ndarray, height: int, width: int, rows: int, cols: int,
                   min_length: float = 1e-6):
    """Split segments (L, 4) `x0, y0, x1, y1` at the grid's quads.

    Returns `(quad, coef, normal)`: quad (S, 2) int (r, c) of each piece's quad, coef (S, 4) the
    bilinear coefficient differences k_{l,q}, normal (S, 2) the unit normal of the whole input
    segment (the direction of l_hat, turned by 90 degrees). Pieces shorter than `min_length` px
    are dropped. Segments are clipped to the frame first.
    """
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    hx, hy = width / (cols - 1), height / (rows - 1)
    quads, coefs, normals = [], [], []
    for x0, y0, x1, y1 in segments:
        if not np.all(np.isfinite([x0, y0, x1, y1])):
            raise ValueError(f"line segment has non-finite coordinates: {(x0, y0, x1, y1)}")
        clipped = clip_segment((x0, y0, x1, y1), width, height)
        if clipped is None:
            continue
        a, b = np.array(clipped[:2]), np.array(clipped[2:])
        d = b - a
        length = float(np.hypot(*d))
        if length < min_length:
            continue
        normal = np.array([-d[1], d[0]]) / length
        ts = [0.0, 1.0]
        if d[0] != 0:
            cs = np.arange(cols) * hx
            ts.extend(((cs - a[0]) / d[0]).tolist())
        if d[1] != 0:
            rs = np.arange(rows) * hy
            ts.extend(((rs - a[1]) / d[1]).tolist())
        ts = np.unique(np.clip(np.array(ts), 0.0, 1.0))
        for ta, tb in zip(ts[:-1], ts[1:]):
            if (tb - ta) * length < min_length:
                continue
            mid = a + 0.5 * (ta + tb) * d
            c = int(np.clip(np.floor(mid[0] / hx), 0, cols - 2))
            r = int(np.clip(np.floor(mid[1] / hy), 0, rows - 2))
            pa, pb = a + ta * d, a + tb * d
            wa = bilinear_weights(pa[0] / hx - c, pa[1] / hy - r)
            wb = bilinear_weights(pb[0] / hx - c, pb[1] / hy - r)
            quads.append((r, c))
            coefs.append(wb - wa)
            normals.append(normal)
    if not quads:
        return np.zeros((0, 2), np.int32), np.zeros((0, 4)), np.zeros((0, 2))
    return np.array(quads, np.int32), np.array(coefs), np.array(normals)
