"""A priori bound on the error of the bilinearly interpolated inverse map, per node cell.

The inverse G = F^-1 is sampled at output nodes s px apart and interpolated bilinearly in between.
Inside the image of one grid cell G is smooth; across the image of a grid line its gradient jumps
(a kink), because F's does. With DG = (DF)^-1, |DG| <= 1 / sigma_min(DF):

- smooth part (Eq. bilinear interpolation error), for a node cell whose preimage lies in cells C:
      e <= s^2 / 8 (max|G_xx| + max|G_yy|),   |D^2 G[h, h]| <= |DG|^3 |T| / (gx gy) |h|^2,
  since D^2 G[h, h] = -DG D^2 F[DG h, DG h] and D^2 F[p, p] = 2 p_x p_y T / (gx gy), T the twist;
  hence e <= s^2 |DG|^3 |T| / (4 gx gy).
- a kink of gradient jump J crossing the node cell: G = smooth + J max(0, phi) locally, phi =
  n.x - d the signed distance to the kink, which in the output is the straight mesh edge (a
  grid-line segment's image). The bilinear interpolant of the ramp max(0, phi) errs by at most
  s (|n_x| + |n_y|) / 4 anywhere; for a known line, by exactly `ramp_error` of phi at the corners
  (used where one kink crosses the node cell; the first bound where two do, near a vertex).
  Across the grid line u = i (between rows r and r + 1), dF/ds_x jumps by the mesh's second
  difference (P[r, i+1] - 2 P[r, i] + P[r, i-1]) / gx, linear along the segment, and
  |jump(DG)| <= |DG_left| |jump(DF)| |DG_right|. Likewise across v = j with gy.

The node cells are found in source space from their four corners' preimages (grid units); a node
cell whose preimage spans more than two cells in either direction gets an infinite bound (it is
refined exactly). Bounds are in px; everything is vectorised over cells and node cells.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "CellTables", "cell_tables", "grid_corners", "newton_constants", "node_cell_bound", "ramp_error",
]

_SQRT2_4 = np.sqrt(2.0) / 4.0
#: The exact ramp term takes the jump as constant over the node cell; it varies a little along
#: the segment and off it (second order in the step): 10 % of margin.
_JUMP_MARGIN = 1.1


class CellTables(NamedTuple):
    """Per-cell and per-grid-line factors of the bound (see the module docstring).

    smooth (rows-1, cols-1): |DG|^3 |T| / (4 gx gy), the factor of s^2;
    kink_v (rows-1, cols): (|n_x|+|n_y|)/4 |jump(DF)| |DG_l| |DG_r| of the vertical line u = i on the
        segment of row cell r (zero on the border lines), the factor of s;
    kink_h (rows, cols-1): the same for the horizontal line v = j on the segment of column cell c.
    jump_v, jump_h: the same without the normal factor, |jump(DF)| |DG_l| |DG_r| (>= |J|);
    line_v (rows-1, cols, 3), line_h (rows, cols-1, 3): each segment's line n_x x + n_y y = d in
        the output (unit n), through the mesh edge;
    newton ((rows-1)*(cols-1),): |DG| |T| (px) per cell, flat, Newton's quadratic-convergence
        constant: inside the cell a step d (grid units) leaves an error of at most
        |DG| |T| / (2 min(gx, gy)) |d|^2 cells, as F is quadratic there (D^2 F = T); inf on folds.
    """

    smooth: np.ndarray
    kink_v: np.ndarray
    kink_h: np.ndarray
    jump_v: np.ndarray
    jump_h: np.ndarray
    line_v: np.ndarray
    line_h: np.ndarray
    newton: np.ndarray


def _sigma_min(jx: np.ndarray, jy: np.ndarray) -> np.ndarray:
    """The smaller singular value of the 2 x 2 matrices [jx jy] (columns (..., 2)); <= 0 on folds.

    sigma_min = (sqrt(|J|_F^2 + 2 |det|) - sqrt(|J|_F^2 - 2 |det|)) / 2, signed by det.
    """
    det = jx[..., 0] * jy[..., 1] - jx[..., 1] * jy[..., 0]
    fro2 = np.sum(jx * jx, axis=-1) + np.sum(jy * jy, axis=-1)
    ad = np.abs(det)
    smin = 0.5 * (np.sqrt(fro2 + 2.0 * ad) - np.sqrt(np.maximum(fro2 - 2.0 * ad, 0.0)))
    return np.where(det > 0, smin, -smin)


def _inverse_jacobian_bound(mesh: np.ndarray, gx: float, gy: float) -> np.ndarray:
    """An upper bound of |DG| = 1 / sigma_min(DF) over each cell, (rows-1, cols-1); inf on folds.

    DF(a, b) = [(Ea + b T) / gx, (Eb + a T) / gy] differs from its value at the cell centre by at
    most |T| / 2 sqrt(1/gx^2 + 1/gy^2) (Frobenius), so by Weyl's inequality
    sigma_min >= sigma_min(DF(1/2, 1/2)) - |T| / 2 sqrt(1/gx^2 + 1/gy^2) over the whole cell.
    """
    p00, p01, p10, p11 = mesh[:-1, :-1], mesh[:-1, 1:], mesh[1:, :-1], mesh[1:, 1:]
    twist = p11 - p10 - p01 + p00
    jx = (p01 - p00 + 0.5 * twist) / gx
    jy = (p10 - p00 + 0.5 * twist) / gy
    dev = 0.5 * np.linalg.norm(twist, axis=-1) * np.hypot(1.0 / gx, 1.0 / gy)
    sigma = _sigma_min(jx, jy) - dev
    with np.errstate(divide="ignore"):
        return np.where(sigma > 1e-9, 1.0 / np.maximum(sigma, 1e-9), np.inf)


def _lines(start: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """(n_x, n_y, d) of the lines through start (..., 2) along seg (..., 2); n = 0 if seg = 0."""
    length = np.linalg.norm(seg, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.where(length > 0, np.stack([-seg[..., 1], seg[..., 0]], -1) / length, 0.0)
    return np.concatenate([n, np.sum(n * start, axis=-1, keepdims=True)], axis=-1)


def _normal_factor(seg: np.ndarray) -> np.ndarray:
    """(|n_x| + |n_y|) / 4 for the unit normal n of output segments seg (..., 2); 1/4 sqrt(2) if 0."""
    length = np.linalg.norm(seg, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = (np.abs(seg[..., 0]) + np.abs(seg[..., 1])) / (4.0 * length)
    return np.where(length > 0, f, _SQRT2_4)


def cell_tables(mesh: np.ndarray, height: int, width: int) -> CellTables:
    """The bound's per-cell factors of a mesh (rows, cols, 2) on a height x width frame."""
    rows, cols = mesh.shape[:2]
    gx, gy = width / (cols - 1), height / (rows - 1)
    inv_sig = _inverse_jacobian_bound(mesh, gx, gy)
    twist = mesh[1:, 1:] - mesh[1:, :-1] - mesh[:-1, 1:] + mesh[:-1, :-1]
    with np.errstate(invalid="ignore"):
        smooth = inv_sig**3 * np.linalg.norm(twist, axis=-1) / (4.0 * gx * gy)
    smooth = np.where(np.isnan(smooth), np.inf, smooth)

    kink_v, jump_v = np.zeros((rows - 1, cols)), np.zeros((rows - 1, cols))
    kink_h, jump_h = np.zeros((rows, cols - 1)), np.zeros((rows, cols - 1))
    line_v = _lines(mesh[:-1], mesh[1:] - mesh[:-1])  # vertical segments (rows-1, cols)
    line_h = _lines(mesh[:, :-1], mesh[:, 1:] - mesh[:, :-1])  # horizontal (rows, cols-1)
    if cols > 2:
        d2x = np.linalg.norm(mesh[:, 2:] - 2.0 * mesh[:, 1:-1] + mesh[:, :-2], axis=-1) / gx
        jump = np.maximum(d2x[:-1], d2x[1:])  # (rows-1, cols-2): lines i = 1 .. cols-2
        normal = _normal_factor(mesh[1:, 1:-1] - mesh[:-1, 1:-1])  # the line's image is straight
        with np.errstate(invalid="ignore"):
            jv = jump * inv_sig[:, :-1] * inv_sig[:, 1:]
        jump_v[:, 1:-1] = np.where(np.isnan(jv), np.inf, jv)
        kink_v[:, 1:-1] = normal * jump_v[:, 1:-1]
    if rows > 2:
        d2y = np.linalg.norm(mesh[2:] - 2.0 * mesh[1:-1] + mesh[:-2], axis=-1) / gy
        jump = np.maximum(d2y[:, :-1], d2y[:, 1:])  # (rows-2, cols-1): lines j = 1 .. rows-2
        normal = _normal_factor(mesh[1:-1, 1:] - mesh[1:-1, :-1])
        with np.errstate(invalid="ignore"):
            jh = jump * inv_sig[:-1] * inv_sig[1:]
        jump_h[1:-1] = np.where(np.isnan(jh), np.inf, jh)
        kink_h[1:-1] = normal * jump_h[1:-1]
    return CellTables(smooth, kink_v, kink_h, jump_v, jump_h, line_v, line_h,
                      _newton(inv_sig, twist))


def _newton(inv_sig: np.ndarray, twist: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        newton = (inv_sig * np.linalg.norm(twist, axis=-1)).reshape(-1)
    return np.where(np.isnan(newton), np.inf, newton)


def newton_constants(mesh: np.ndarray, gx: float, gy: float) -> np.ndarray:
    """`CellTables.newton` alone: |DG| |T| per cell, flat, inf on folds."""
    twist = mesh[1:, 1:] - mesh[1:, :-1] - mesh[:-1, 1:] + mesh[:-1, :-1]
    return _newton(_inverse_jacobian_bound(mesh, gx, gy), twist)


def _cell_range(c00, c01, c10, c11, n_cells: int, margin: float):
    """The first and last cell index reached by four corners' coordinates (grid units)."""
    lo = np.minimum(np.minimum(c00, c01), np.minimum(c10, c11)) - margin
    hi = np.maximum(np.maximum(c00, c01), np.maximum(c10, c11)) + margin
    first = np.clip(np.floor(lo), 0, n_cells - 1).astype(np.intp)
    last = np.clip(np.floor(hi), 0, n_cells - 1).astype(np.intp)
    return first, last


def ramp_error(f00, f01, f10, f11) -> np.ndarray:
    """max over the unit square of |bilinear interpolant of max(0, phi) - max(0, phi)|, phi linear
    with corner values f00 (0, 0), f01 (1, 0), f10 (0, 1), f11 (1, 1) (any shape, px).

    The error e is continuous and bilinear on each side of the line phi = 0 (there it is
    sum w_k max(0, f_k) or sum w_k max(0, -f_k)), and a bilinear function has no interior maximum,
    so e peaks on the square's edges or on the line. On an edge whose ends differ in sign it peaks
    at the crossing, |f_a| |f_b| / (|f_a| + |f_b|); along the line between its two crossings A, B it
    is the quadratic sum_k max(0, f_k) w_k(A + t (B - A)), maximised over t in [0, 1].
    Zero where phi keeps one sign."""
    f00, f01, f10, f11 = (np.asarray(x, dtype=np.float64) for x in (f00, f01, f10, f11))
    best = np.zeros(np.broadcast(f00, f01, f10, f11).shape)
    # The two crossings A, B in the square's coordinates (xi, eta), in edge order.
    xa, ea, xb, eb = (np.full(best.shape, np.nan) for _ in range(4))
    first = np.zeros(best.shape, dtype=bool)  # A set
    count = np.zeros(best.shape, dtype=np.int8)
    with np.errstate(invalid="ignore", divide="ignore"):
        for fa, fb, xi0, xi1, et0, et1 in ((f00, f01, 0, 1, 0, 0), (f10, f11, 0, 1, 1, 1),
                                           (f00, f10, 0, 0, 0, 1), (f01, f11, 1, 1, 0, 1)):
            cross = (fa > 0) != (fb > 0)
            aa, ab = np.abs(fa), np.abs(fb)
            t = aa / (aa + ab)
            best = np.where(cross, np.maximum(best, aa * ab / (aa + ab)), best)
            xi, eta = xi0 + t * (xi1 - xi0), et0 + t * (et1 - et0)
            to_a, to_b = cross & ~first, cross & first
            xa, ea = np.where(to_a, xi, xa), np.where(to_a, eta, ea)
            xb, eb = np.where(to_b, xi, xb), np.where(to_b, eta, eb)
            first |= cross
            count += cross
        # Along the line: e = c0 + c1 xi + c2 eta + c3 xi eta with the corners' positive parts.
        g00, g01, g10, g11 = (np.maximum(x, 0.0) for x in (f00, f01, f10, f11))
        c1, c2, c3 = g01 - g00, g10 - g00, g11 - g10 - g01 + g00
        dx, de = xb - xa, eb - ea
        beta = c1 * dx + c2 * de + c3 * (xa * de + ea * dx)
        gamma = c3 * dx * de
        t = np.clip(np.where(gamma < 0, -beta / (2.0 * gamma), 0.0), 0.0, 1.0)
        xi, eta = xa + t * dx, ea + t * de
        line = g00 + c1 * xi + c2 * eta + c3 * xi * eta
    return np.where(count == 2, np.maximum(best, line), best)


def node_cell_bound(
    tables: CellTables, u: tuple, v: tuple, step: float, origin: tuple | None = None,
    above: float = 0.0, margin: float = 1e-3,
) -> np.ndarray:
    """Bound (px) of the interpolation error in node cells of side `step` px, from their corners.

    u, v: the four corners' source positions in grid units, (u00, u01, u10, u11) and likewise v,
    1-D arrays or views of one shape; origin: the output position (x, y) of corner 00 (px), or
    None. A node cell crossed by the grid line u = i (its corners' u on both sides, `margin`
    cells of slack) adds step * kink_v there (the larger of the two row segments it may touch),
    likewise for v = j; the smooth term is the largest of the (at most 2 x 2) cells it touches,
    times step^2. Where that exceeds `above`, only one line crosses and `origin` is given, the
    kink term is 1.1 jump times `ramp_error` of the corners' distances to the kink's line instead.
    A node cell reaching over more than two cells gets inf.
    """
    rows1, cols1 = tables.smooth.shape
    c0, c1 = _cell_range(*u, cols1, margin)
    r0, r1 = _cell_range(*v, rows1, margin)
    sm = tables.smooth
    smooth = np.maximum(np.maximum(sm[r0, c0], sm[r0, c1]), np.maximum(sm[r1, c0], sm[r1, c1]))
    smooth *= step * step
    cross_v, cross_h = c1 > c0, r1 > r0  # straddles the vertical line i = c1 / horizontal j = r1
    kv = np.where(cross_v, np.maximum(tables.kink_v[r0, c1], tables.kink_v[r1, c1]), 0.0) * step
    kh = np.where(cross_h, np.maximum(tables.kink_h[r1, c0], tables.kink_h[r1, c1]), 0.0) * step
    bound = smooth + kv + kh
    if origin is not None:
        x0, y0 = (np.broadcast_to(np.asarray(o, np.float64), c0.shape) for o in origin)
        for only, line, jump, rr, cc in ((cross_v & ~cross_h, tables.line_v, tables.jump_v, r0, c1),
                                         (cross_h & ~cross_v, tables.line_h, tables.jump_h, r1, c0)):
            sel = np.nonzero(only & (bound > above))
            if not sel[0].size:
                continue
            r, c = rr[sel], cc[sel]
            ln = line[r, c]
            xa, ya = x0[sel], y0[sel]
            base = ln[:, 0] * xa + ln[:, 1] * ya - ln[:, 2]
            dxs, dys = ln[:, 0] * step, ln[:, 1] * step
            with np.errstate(invalid="ignore"):
                exact = _JUMP_MARGIN * jump[r, c] * ramp_error(base, base + dxs, base + dys,
                                                                 base + dxs + dys)
            bound[sel] = smooth[sel] + np.where(np.isnan(exact), np.inf, exact)
    too_wide = (c1 - c0 > 1) | (r1 - r0 > 1)
    return np.where(too_wide | np.isnan(bound), np.inf, bound)


def grid_corners(g: np.ndarray) -> tuple:
    """The four corner views (g00, g01, g10, g11) of every cell of a node grid g (ny+1, nx+1)."""
    return g[:-1, :-1], g[:-1, 1:], g[1:, :-1], g[1:, 1:]
