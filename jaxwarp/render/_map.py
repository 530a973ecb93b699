"""The piecewise-bilinear mesh map F, its Jacobian, and its inverse at points by Newton's method.

A mesh is (rows, cols, 2): the OUTPUT position (x, y) of every vertex of the uniform source grid
(`projection.uniform_grid`), vertex (r, c) sitting at (c*gx, r*gy) with gx = W/(cols-1) and
gy = H/(rows-1). Inside grid cell (r, c) a source point s with local coordinates
a = s_x/gx - c, b = s_y/gy - r in [0, 1] maps to

    F(s) = P00 + a (P01 - P00) + b (P10 - P00) + a b (P11 - P10 - P01 + P00),

P_ij = mesh[r + i, c + j]. Coordinates are continuous: the image spans [0, W] x [0, H] and pixel
(i, j) covers [j, j+1) x [i, i+1).
"""

from __future__ import annotations

import numpy as np

__all__ = ["warp_points", "warp_jacobian", "invert_points"]


def _check_mesh(mesh: np.ndarray) -> np.ndarray:
    m = np.asarray(mesh, dtype=np.float64)
    if m.ndim != 3 or m.shape[-1] != 2 or m.shape[0] < 2 or m.shape[1] < 2:
        raise ValueError(f"a mesh is (rows>=2, cols>=2, 2), got shape {np.shape(mesh)}")
    if not np.all(np.isfinite(m)):
        raise ValueError("mesh has non-finite vertices")
    return m


def _check_size(height: int, width: int) -> tuple[int, int]:
    if int(height) != height or int(width) != width or height < 1 or width < 1:
        raise ValueError(f"frame size must be positive integers, got height={height!r}, width={width!r}")
    return int(height), int(width)


def _cell_coefficients(mesh: np.ndarray) -> np.ndarray:
    """Per-cell bilinear coefficients, ((rows-1)*(cols-1), 4, 2): P00, P01-P00, P10-P00, twist."""
    p00 = mesh[:-1, :-1]
    ea = mesh[:-1, 1:] - p00
    eb = mesh[1:, :-1] - p00
    tw = mesh[1:, 1:] - mesh[1:, :-1] - mesh[:-1, 1:] + p00
    return np.stack([p00, ea, eb, tw], axis=2).reshape(-1, 4, 2)


def _coefficient_table(mesh: np.ndarray, dtype=np.float64) -> np.ndarray:
    """The same coefficients as eight rows (8, n_cells): P00x, P00y, Eax, Eay, Ebx, Eby, Tx, Ty."""
    rows, cols = mesh.shape[:2]
    out = np.empty((4, 2, rows - 1, cols - 1), dtype=dtype)
    m = np.moveaxis(mesh, -1, 0)  # (2, rows, cols)
    p00, p01, p10, p11 = m[:, :-1, :-1], m[:, :-1, 1:], m[:, 1:, :-1], m[:, 1:, 1:]
    out[0] = p00
    np.subtract(p01, p00, out=out[1])
    np.subtract(p10, p00, out=out[2])
    out[3] = p11 - p10 - p01 + p00
    return out.reshape(8, -1)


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
    settle: float | np.ndarray = 0.0,
    left: list | None = None,
) -> int:
    """Newton on F(u, v) = o in grid units (u = s_x / gx, v = s_y / gy), updating u, v in place.

    `coef` is `_coefficient_table(mesh)`. In cell (r, c) with a = u - c, b = v - r:
    F = P00 + a Ea + b (Eb + a T), dF/da = Ea + b T, dF/db = Eb + a T, and the step
    (da, db) = [dF/da dF/db]^-1 (o - F) moves u, v directly. Near-singular cells
    (det <= 1e-6 |J|^2, a fold) take the fixed-point step (o - F) / cell size. Steps are clamped to
    8 cells. A point stops once its step is below `tol` grid units, or below `settle` (one value,
    or one per cell, indexed like the cells) while it stays in its cell: F is quadratic there, so
    the error after a step d is at most |DG| |T| |d|^2 / 2 (Eq. Newton's quadratic convergence),
    which the caller keeps below `tol` by its choice of `settle`. Returns the iterations run;
    `left`, when given, gets the indices of the points still moving after `max_iter` appended
    (Newton can cycle between two cells across a strong kink of F).
    u, v, ox, oy: 1-D arrays of one float dtype.
    """
    cmax, rmax = float(cols - 2), float(rows - 2)
    per_cell = np.ndim(settle) > 0
    active = None  # None: every point
    ua, va, oxa, oya = u, v, ox, oy
    for it in range(1, max_iter + 1):
        c = np.floor(ua)
        np.clip(c, 0.0, cmax, out=c)
        r = np.floor(va)
        np.clip(r, 0.0, rmax, out=r)
        a = ua - c
        b = va - r
        k = (r * (cols - 1) + c).astype(np.intp)
        p0x, p0y, eax, eay, ebx, eby, tx, ty = (np.take(row, k) for row in coef)
        fax = eax + b * tx
        fay = eay + b * ty
        fbx = ebx + a * tx
        fby = eby + a * ty
        rx = oxa - (p0x + a * eax + b * fbx)
        ry = oya - (p0y + a * eay + b * fby)
        det = fax * fby - fbx * fay
        norm2 = fax * fax + fay * fay + fbx * fbx + fby * fby
        good = det > 1e-6 * norm2
        if np.all(good):
            inv = 1.0 / det
            du = (fby * rx - fbx * ry) * inv
            dv = (fax * ry - fay * rx) * inv
        else:
            inv = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)
            du = (fby * rx - fbx * ry) * inv
            dv = (fax * ry - fay * rx) * inv
            bad = ~good
            scale = 1.0 / np.sqrt(np.maximum(norm2[bad] * 0.5, 1e-12))
            du[bad] = rx[bad] * scale
            dv[bad] = ry[bad] * scale
        np.clip(du, -8.0, 8.0, out=du)
        np.clip(dv, -8.0, 8.0, out=dv)
        ua = ua + du
        va = va + dv
        if active is None:
            u[:] = ua
            v[:] = va
        else:
            u[active] = ua
            v[active] = va
        step = np.maximum(np.abs(du), np.abs(dv))
        keep = step >= tol
        if per_cell or settle > tol:
            # The cell after the step (clamped like c, r: border cells extend past the frame).
            moved = (np.clip(np.floor(ua), 0.0, cmax) != c) | (np.clip(np.floor(va), 0.0, rmax) != r)
            limit = np.take(settle, k) if per_cell else settle
            # Fold fallbacks and clamped steps are not Newton steps: those points go on.
            keep &= (step >= limit) | moved | ~good | (step >= 8.0)
        if not np.any(keep):
            return it
        idx = np.flatnonzero(keep)
        active = idx if active is None else active[idx]
        ua, va, oxa, oya = ua[idx], va[idx], oxa[idx], oya[idx]
    if left is not None:
        left.append(np.arange(u.size) if active is None else active)
    return max_iter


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
    _newton_uv(_coefficient_table(m), rows, cols, u, v, o[:, 0].copy(), o[:, 1].copy(), tol, max_iter)
    return np.stack([u * gx, v * gy], axis=-1).reshape(shape)
