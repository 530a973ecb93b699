"""A priori bound on the error of the bilinearly interpolated inverse map, per node cell.

The inverse G = F^-1 is sampled at output nodes s px apart and interpolated bilinearly in between.
Inside the image of one grid cell G is smooth; across the image of a grid line its gradient jumps
(a kink), because F's does. With DG = (DF)^-1, |DG| <= 1 / sigma_min(DF):

- smooth part (Eq. bilinear interpolation error), for a node cell whose preimage lies in cells C:
      e <= s^2 / 8 (max|G_xx| + max|G_yy|),   |D^2 G[h, h]| <= |DG|^3 |T| / (gx gy) |h|^2,
  since D^2 G[h, h] = -DG D^2 F[DG h, DG h] and D^2 F[p, p] = 2 p_x p_y T / (gx gy), T the twist;
  hence e <= s^2 |DG|^3 |T| / (4 gx gy).
- a kink of gradient jump J crossing the node cell: G = smooth + J max(0, n.x - d) locally, and
  the bilinear interpolant of a ramp errs by at most J s (|n_x| + |n_y|) / 4, n the unit normal
  of the kink in the output (the image of a grid-line segment is the straight mesh edge).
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

__all__ = ["CellTables", "cell_tables", "grid_corners", "node_cell_bound"]

_SQRT2_4 = np.sqrt(2.0) / 4.0


class CellTables(NamedTuple):
    """Per-cell and per-grid-line factors of the bound (see the module docstring).

    smooth (rows-1, cols-1): |DG|^3 |T| / (4 gx gy), the factor of s^2;
    kink_v (rows-1, cols): (|n_x|+|n_y|)/4 |jump(DF)| |DG_l| |DG_r| of the vertical line u = i on the
        segment of row cell r (zero on the border lines), the factor of s;
    kink_h (rows, cols-1): the same for the horizontal line v = j on the segment of column cell c.
    newton ((rows-1)*(cols-1),): |DG| |T| (px) per cell, flat, Newton's quadratic-convergence
        constant: inside the cell a step d (grid units) leaves an error of at most
        |DG| |T| / (2 min(gx, gy)) |d|^2 cells, as F is quadratic there (D^2 F = T); inf on folds.
    """

    smooth: np.ndarray
    kink_v: np.ndarray
    kink_h: np.ndarray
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

    kink_v = np.zeros((rows - 1, cols))
    kink_h = np.zeros((rows, cols - 1))
    if cols > 2:
        d2x = np.linalg.norm(mesh[:, 2:] - 2.0 * mesh[:, 1:-1] + mesh[:, :-2], axis=-1) / gx
        jump = np.maximum(d2x[:-1], d2x[1:])  # (rows-1, cols-2): lines i = 1 .. cols-2
        normal = _normal_factor(mesh[1:, 1:-1] - mesh[:-1, 1:-1])  # the line's image is straight
        with np.errstate(invalid="ignore"):
            kv = normal * jump * inv_sig[:, :-1] * inv_sig[:, 1:]
        kink_v[:, 1:-1] = np.where(np.isnan(kv), np.inf, kv)
    if rows > 2:
        d2y = np.linalg.norm(mesh[2:] - 2.0 * mesh[1:-1] + mesh[:-2], axis=-1) / gy
        jump = np.maximum(d2y[:, :-1], d2y[:, 1:])  # (rows-2, cols-1): lines j = 1 .. rows-2
        normal = _normal_factor(mesh[1:-1, 1:] - mesh[1:-1, :-1])
        with np.errstate(invalid="ignore"):
            kh = normal * jump * inv_sig[:-1] * inv_sig[1:]
        kink_h[1:-1] = np.where(np.isnan(kh), np.inf, kh)
    with np.errstate(invalid="ignore"):
        newton = (inv_sig * np.linalg.norm(twist, axis=-1)).reshape(-1)
    newton = np.where(np.isnan(newton), np.inf, newton)
    return CellTables(smooth, kink_v, kink_h, newton)


def _cell_range(c00, c01, c10, c11, n_cells: int, margin: float):
    """The first and last cell index reached by four corners' coordinates (grid units)."""
    lo = np.minimum(np.minimum(c00, c01), np.minimum(c10, c11)) - margin
    hi = np.maximum(np.maximum(c00, c01), np.maximum(c10, c11)) + margin
    first = np.clip(np.floor(lo), 0, n_cells - 1).astype(np.intp)
    last = np.clip(np.floor(hi), 0, n_cells - 1).astype(np.intp)
    return first, last


def node_cell_bound(
    tables: CellTables, u: tuple, v: tuple, step: float, margin: float = 1e-3
) -> np.ndarray:
    """Bound (px) of the interpolation error in node cells of side `step` px, from their corners.

    u, v: the four corners' source positions in grid units, (u00, u01, u10, u11) and likewise v,
    arrays of any one shape. A node cell crossed by the grid line u = i (its corners' u on both
    sides, `margin` cells of slack) adds step * kink_v there (the larger of the two row segments it
    may touch), likewise for v = j; the smooth term is the largest of the (at most 2 x 2) cells it
    touches, times step^2. A node cell reaching over more than two cells gets inf.
    """
    rows1, cols1 = tables.smooth.shape
    c0, c1 = _cell_range(*u, cols1, margin)
    r0, r1 = _cell_range(*v, rows1, margin)
    sm = tables.smooth
    smooth = np.maximum(np.maximum(sm[r0, c0], sm[r0, c1]), np.maximum(sm[r1, c0], sm[r1, c1]))
    # c1 == c0 + 1: the node cell straddles the vertical line i = c1 (an interior line).
    kv = np.where(c1 > c0, np.maximum(tables.kink_v[r0, c1], tables.kink_v[r1, c1]), 0.0)
    kh = np.where(r1 > r0, np.maximum(tables.kink_h[r1, c0], tables.kink_h[r1, c1]), 0.0)
    bound = step * step * smooth + step * (kv + kh)
    too_wide = (c1 - c0 > 1) | (r1 - r0 > 1)
    return np.where(too_wide | np.isnan(bound), np.inf, bound)


def grid_corners(g: np.ndarray) -> tuple:
    """The four corner views (g00, g01, g10, g11) of every cell of a node grid g (ny+1, nx+1)."""
    return g[:-1, :-1], g[:-1, 1:], g[1:, :-1], g[1:, 1:]
