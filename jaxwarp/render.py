"""Rendering: the piecewise-bilinear mesh map, its inverse as remap tables, and frame warping.

A mesh is (rows, cols, 2): the OUTPUT position (x, y) of every vertex of the uniform source grid
(`projection.uniform_grid`), vertex (r, c) sitting at (c*gx, r*gy) with gx = W/(cols-1) and
gy = H/(rows-1). Inside grid cell (r, c) a source point s with local coordinates
a = s_x/gx - c, b = s_y/gy - r in [0, 1] maps to

    F(s) = P00 + a (P01 - P00) + b (P10 - P00) + a b (P11 - P10 - P01 + P00),

P_ij = mesh[r + i, c + j]. Coordinates are continuous: the image spans [0, W] x [0, H] and pixel
(i, j) covers [j, j+1) x [i, i+1). OpenCV's remap samples pixel centre m for a map value m, i.e.
continuous coordinate m + 0.5; the conversion happens only in `inverse_maps`.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = [
    "warp_points",
    "warp_jacobian",
    "invert_points",
    "inverse_maps",
    "remap_frame",
    "render_frame",
]


def _check_mesh(mesh: np.ndarray) -> np.ndarray:
    m = np.asarray(mesh, dtype=np.float64)
    if m.ndim != 3 or m.shape[-1] != 2 or m.shape[0] < 2 or m.shape[1] < 2:
        raise ValueError(f"a mesh is (rows>=2, cols>=2, 2), got shape {np.shape(mesh)}")
    if not np.all(np.isfinite(m)):
        raise ValueError("mesh has non-finite vertices")
    return m


def _cell_coefficients(mesh: np.ndarray) -> np.ndarray:
    """Per-cell bilinear coefficients, ((rows-1)*(cols-1), 4, 2): P00, P01-P00, P10-P00, twist."""
    p00 = mesh[:-1, :-1]
    ea = mesh[:-1, 1:] - p00
    eb = mesh[1:, :-1] - p00
    tw = mesh[1:, 1:] - mesh[1:, :-1] - mesh[:-1, 1:] + p00
    return np.stack([p00, ea, eb, tw], axis=2).reshape(-1, 4, 2)


def _locate(points: np.ndarray, height: int, width: int, rows: int, cols: int):
    """Cell index and local coordinates (a, b) of source points; the cell is clamped, (a, b) not."""
    u = points[..., 0] * ((cols - 1) / width)
    v = points[..., 1] * ((rows - 1) / height)
    c = np.clip(np.floor(u), 0, cols - 2).astype(np.intp)
    r = np.clip(np.floor(v), 0, rows - 2).astype(np.intp)
    return r * (cols - 1) + c, u - c, v - r


def _evaluate(coef: np.ndarray, idx: np.ndarray, a: np.ndarray, b: np.ndarray, jacobian: bool):
    k = coef[idx]  # (..., 4, 2)
    a2, b2 = a[..., None], b[..., None]
    val = k[..., 0, :] + a2 * k[..., 1, :] + b2 * k[..., 2, :] + (a2 * b2) * k[..., 3, :]
    if not jacobian:
        return val, None, None
    return val, k[..., 1, :] + b2 * k[..., 3, :], k[..., 2, :] + a2 * k[..., 3, :]


def warp_points(mesh: np.ndarray, height: int, width: int, points: np.ndarray) -> np.ndarray:
    """Map source points (..., 2) through the piecewise-bilinear mesh map F (module docstring).

    Points outside [0, W] x [0, H] use the bilinear polynomial of the nearest border cell, evaluated
    at unclamped local coordinates (a, b): the map is continued smoothly past the frame, e.g. a point
    left of the frame in row-cell r follows the cell (r, 0)'s polynomial with a < 0.
    """
    m = _check_mesh(mesh)
    rows, cols = m.shape[:2]
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1] != 2:
        raise ValueError(f"points must be (..., 2), got shape {p.shape}")
    idx, a, b = _locate(p, height, width, rows, cols)
    val, _, _ = _evaluate(_cell_coefficients(m), idx, a, b, jacobian=False)
    return val


def warp_jacobian(mesh: np.ndarray, height: int, width: int, points: np.ndarray) -> np.ndarray:
    """The Jacobian dF/ds (..., 2, 2) of the mesh map at source points, [i, j] = dF_i / ds_j.

    dF/ds_x = (P01 - P00 + b T) / gx, dF/ds_y = (P10 - P00 + a T) / gy, T the cell's twist.
    """
    m = _check_mesh(mesh)
    rows, cols = m.shape[:2]
    p = np.asarray(points, dtype=np.float64)
    idx, a, b = _locate(p, height, width, rows, cols)
    _, fa, fb = _evaluate(_cell_coefficients(m), idx, a, b, jacobian=True)
    gx, gy = width / (cols - 1), height / (rows - 1)
    return np.stack([fa / gx, fb / gy], axis=-1)


def _flat_coefficients(mesh: np.ndarray) -> np.ndarray:
    """Per-cell coefficients as one (n_cells, 8) table: P00, Ea = P01-P00, Eb = P10-P00, T."""
    return np.ascontiguousarray(_cell_coefficients(mesh).reshape(-1, 8))


def _newton_uv(
    coef: np.ndarray,
    rows: int,
    cols: int,
    u: np.ndarray,
    v: np.ndarray,
    ox: np.ndarray,
    oy: np.ndarray,
    tol: float,
    max_iter: int,
) -> None:
    """Newton on F(u, v) = o in grid units (u = s_x / gx, v = s_y / gy), updating u, v in place.

    In cell (r, c) with a = u - c, b = v - r: F = P00 + a Ea + b (Eb + a T), dF/da = Ea + b T,
    dF/db = Eb + a T, and the step (da, db) = [dF/da dF/db]^-1 (o - F) moves u, v directly.
    Near-singular cells (det <= 1e-6 |J|^2, a fold) take the fixed-point step (o - F) / cell size.
    Steps are clamped to 8 cells. A point stops once its step is below `tol` grid units.
    """
    cmax, rmax = float(cols - 2), float(rows - 2)
    active = np.arange(u.size)
    ua, va, oxa, oya = u, v, ox, oy
    for _ in range(max_iter):
        c = np.clip(np.floor(ua), 0.0, cmax)
        r = np.clip(np.floor(va), 0.0, rmax)
        a = ua - c
        b = va - r
        k = coef[(r * (cols - 1) + c).astype(np.intp)]
        fax = k[:, 2] + b * k[:, 6]
        fay = k[:, 3] + b * k[:, 7]
        fbx = k[:, 4] + a * k[:, 6]
        fby = k[:, 5] + a * k[:, 7]
        rx = oxa - (k[:, 0] + a * k[:, 2] + b * fbx)
        ry = oya - (k[:, 1] + a * k[:, 3] + b * fby)
        det = fax * fby - fbx * fay
        norm2 = fax * fax + fay * fay + fbx * fbx + fby * fby
        good = det > 1e-6 * norm2
        inv = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)
        du = (fby * rx - fbx * ry) * inv
        dv = (fax * ry - fay * rx) * inv
        if not np.all(good):
            bad = ~good
            du[bad] = rx[bad] / np.sqrt(np.maximum(norm2[bad] * 0.5, 1e-12))
            dv[bad] = ry[bad] / np.sqrt(np.maximum(norm2[bad] * 0.5, 1e-12))
        np.clip(du, -8.0, 8.0, out=du)
        np.clip(dv, -8.0, 8.0, out=dv)
        ua = ua + du
        va = va + dv
        u[active] = ua
        v[active] = va
        keep = np.maximum(np.abs(du), np.abs(dv)) >= tol
        if not np.any(keep):
            return
        active, ua, va, oxa, oya = active[keep], ua[keep], va[keep], oxa[keep], oya[keep]


def invert_points(
    mesh: np.ndarray,
    height: int,
    width: int,
    targets: np.ndarray,
    *,
    init: np.ndarray | None = None,
    tol: float = 1e-6,
    max_iter: int = 30,
) -> np.ndarray:
    """Source points s (..., 2) with F(s) = o for output points o (..., 2), by Newton's method.

    s <- s + J(s)^-1 (o - F(s)), started at `init` or else at s = 2 o - F(o) (one fixed-point step
    of s = o - D(s), D(s) = F(s) - s). Converges quadratically wherever F is locally invertible; on
    folded cells it falls back to fixed-point steps and the result is a finite best effort. `tol`
    is in grid-cell units. Points outside the frame use the border cells' extension
    (`warp_points`).
    """
    m = _check_mesh(mesh)
    rows, cols = m.shape[:2]
    gx, gy = width / (cols - 1), height / (rows - 1)
    o = np.asarray(targets, dtype=np.float64)
    shape = o.shape
    o = o.reshape(-1, 2)
    s0 = 2.0 * o - warp_points(m, height, width, o) if init is None else np.asarray(init, np.float64)
    s0 = s0.reshape(-1, 2)
    u = s0[:, 0] / gx
    v = s0[:, 1] / gy
    _newton_uv(_flat_coefficients(m), rows, cols, u, v, o[:, 0].copy(), o[:, 1].copy(), tol, max_iter)
    return np.stack([u * gx, v * gy], axis=-1).reshape(shape)


def _node_axis(n_pix: int, step: float) -> tuple[int, np.ndarray]:
    """Coarse node count n and positions (k + 0.5) n_pix / n: cv2.resize's pixel-centre grid."""
    n = max(2, int(round(n_pix / step)))
    return n, (np.arange(n, dtype=np.float64) + 0.5) * (n_pix / n)


def _extend_edges(img: np.ndarray, n: int, n_pix: int, axis: int) -> None:
    """Replace cv2.resize's clamped border strips along `axis` by linear extrapolation, in place.

    Output pixel p samples node coordinate q = (p + 0.5) n / n_pix - 0.5; pixels with q < 0 or
    q > n - 1 get the line through the two nearest pixels inside [0, n - 1].
    """
    q = (np.arange(n_pix) + 0.5) * (n / n_pix) - 0.5
    inside = np.nonzero((q >= 0) & (q <= n - 1))[0]
    lo, hi = inside[0], inside[-1]
    view = np.moveaxis(img, axis, 0)
    if lo > 0:
        slope = (view[lo + 1] - view[lo]) / (q[lo + 1] - q[lo])
        for p in range(lo):
            view[p] = view[lo] + (q[p] - q[lo]) * slope
    if hi < n_pix - 1:
        slope = (view[hi] - view[hi - 1]) / (q[hi] - q[hi - 1])
        for p in range(hi + 1, n_pix):
            view[p] = view[hi] + (q[p] - q[hi]) * slope


def _default_step(mesh: np.ndarray, height: int, width: int) -> float:
    """Half the smaller grid-cell side, capped at 8 px and floored at 2 px."""
    rows, cols = mesh.shape[:2]
    return float(np.clip(0.5 * min(width / (cols - 1), height / (rows - 1)), 2.0, 8.0))


def inverse_maps(
    mesh: np.ndarray, height: int, width: int, *, step: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Remap tables (map_x, map_y), float32 (H, W): the source of every output pixel, for cv2.remap.

    For output pixel (i, j), centre o = (j + 0.5, i + 0.5), the source s = F^-1(o) is solved to
    ~1e-3 px (`invert_points`, Newton, warm-started from a 4x coarser solve) on a grid of output
    nodes `step` px apart, placed at cv2.resize's sample centres, and interpolated bilinearly to
    full resolution with cv2.resize (edge strips linearly extrapolated). The tables hold s - 0.5,
    OpenCV's pixel-centre convention. Interpolation error: O(step^2) times the inverse's curvature
    plus O(step) times its slope jumps across the images of grid lines; for smooth meshes a few
    hundredths of a pixel (worst ~0.15 px on a full 110-degree stereographic mesh with a bump) at
    the default step, half a grid cell capped at 8 px. Smaller steps are more accurate and slower.
    """
    m = _check_mesh(mesh)
    step = _default_step(m, height, width) if step is None else float(step)
    if step < 2:
        raise ValueError(f"step must be at least 2 px, got {step!r}")
    nx, xs = _node_axis(width, step)
    ny, ys = _node_axis(height, step)
    nodes = np.stack(np.meshgrid(xs, ys), axis=-1)
    # Warm start: solve on a 4x coarser node grid, interpolate its displacement (s - o).
    cx, cxs = _node_axis(width, 4 * step)
    cy, cys = _node_axis(height, 4 * step)
    coarse_nodes = np.stack(np.meshgrid(cxs, cys), axis=-1)
    coarse = invert_points(m, height, width, coarse_nodes, tol=1e-3)
    init = nodes + cv2.resize(coarse - coarse_nodes, (nx, ny), interpolation=cv2.INTER_LINEAR)
    tol = 1e-3 / max(width / (m.shape[1] - 1), height / (m.shape[0] - 1))
    src = invert_points(m, height, width, nodes, init=init, tol=tol)
    maps = []
    for ch in range(2):
        node_map = (src[..., ch] - 0.5).astype(np.float32)
        full = cv2.resize(node_map, (width, height), interpolation=cv2.INTER_LINEAR)
        _extend_edges(full, nx, width, axis=1)
        _extend_edges(full, ny, height, axis=0)
        maps.append(full)
    return maps[0], maps[1]


def remap_frame(frame: np.ndarray, map_x: np.ndarray, map_y: np.ndarray) -> np.ndarray:
    """cv2.remap, bilinear, border replicated (samples a hair outside the frame take the edge)."""
    return cv2.remap(frame, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def render_frame(frame: np.ndarray, mesh: np.ndarray, *, step: float | None = None) -> np.ndarray:
    """Warp a frame (H, W, C) by a mesh: out(o) = frame(F^-1(o)), bilinear, border replicated.

    The output has the input's size: nothing is cropped and, with border replication, a mesh whose
    border stays on the frame border leaves no black edges.
    """
    img = np.asarray(frame)
    if img.ndim not in (2, 3):
        raise ValueError(f"frame must be (H, W) or (H, W, C), got shape {img.shape}")
    height, width = img.shape[:2]
    map_x, map_y = inverse_maps(mesh, height, width, step=step)
    return remap_frame(img, map_x, map_y)
