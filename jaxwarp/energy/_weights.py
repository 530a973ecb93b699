"""The weights `stack_block` folds into a `Block`: normalised terms and the line taper near faces.

With `Config.normalise` the weights do not depend on the mesh density or the frame size, so a
preset tuned at one of them holds at the others. The spatial smoothness and edge-bending terms
already do not: over a mesh of spacing h, sum_edges |X_i - X_j|^2 tends to the Dirichlet integral
of the displacement, independent of h. The others are normalised to match:

- face, temporal, second-difference and anchor, per unit area: each vertex carries its cell's
  area h_x h_y / u^2, so each term tends to an integral over the face region or the frame (as
  the paper's sums over vertices do on its own mesh);
- face scale: (a_k - 1)^2 weighed as the displacement it moves the face region by,
  sum_i m_ki (h_x h_y / u^2) |u_i - u_bar_k|^2;
- lines, per unit of length: each piece's residual (the normal displacement across it, about
  l dX/ds) is weighted u / l, so a line's term tends to u times the integral of (dX_n/ds)^2 along
  it, whatever the number of quads it crosses.

(Averaging each face's residuals over its vertices instead, so that every face counts once
whatever its size, was tried: small faces then outweigh everything near them, bend lines and pull
the border; bench/results/tune.md.)

The unit of length u = max(H, W) / 64 is the default mesh's cell, so that the default mesh sees
the same numbers either way; every normalised term then scales as the square of the frame size,
like the smoothness. The line taper is separate from the normalisation (`line_taper`).
"""

from __future__ import annotations

import numpy as np

from .._config import Config

__all__ = ["LENGTH_CELLS", "length_unit", "piece_lengths", "region_moments", "line_taper",
           "line_piece_weights", "face_vertex_weights", "face_scale_weights", "temporal_weight",
           "accel_weight", "anchor_weight"]

LENGTH_CELLS = 64


def length_unit(height: int, width: int) -> float:
    """u = max(H, W) / 64 px: the unit of length of the normalised weights."""
    return max(int(height), int(width)) / LENGTH_CELLS


def piece_lengths(coef: np.ndarray, cell: tuple[float, float]) -> np.ndarray:
    """Length (S,) px of each line piece from its bilinear coefficient differences k (S, 4).

    The undeformed quad maps k to l_hat = sum_j k_j p_j; corners 1 and 3 lie one cell right of
    0 and 2, corners 2 and 3 one cell below 0 and 1, and sum_j k_j = 0, so
    l_hat = (h_x (k_1 + k_3), h_y (k_2 + k_3)) and the length is its norm.
    """
    k = np.asarray(coef, dtype=np.float64).reshape(-1, 4)
    hx, hy = cell
    return np.hypot(hx * (k[:, 1] + k[:, 3]), hy * (k[:, 2] + k[:, 3]))


def region_moments(member: np.ndarray, grid: np.ndarray, cell: tuple[float, float]):
    """Centre (F, 2), covariance (F, 2, 2) and mass (F,) of each face region on the source grid.

    With m_ki the membership of vertex i at p_i: N_k = sum_i m_ki, c_k = sum_i m_ki p_i / N_k and
    Sigma_k = sum_i m_ki (p_i - c_k)(p_i - c_k)^T / N_k + diag(h_x^2, h_y^2) / 12, the second term
    being the spread of each vertex's own cell (a uniform h_x x h_y rectangle), which keeps Sigma_k
    invertible for a region of one row of vertices. A uniform ellipse of semi-axes a, b has
    4 Sigma = diag(a^2, b^2).
    """
    m = np.asarray(member, dtype=np.float64)
    F = m.shape[0]
    p = np.asarray(grid, dtype=np.float64).reshape(-1, 2)
    w = m.reshape(F, -1)
    mass = w.sum(axis=1)
    safe = np.where(mass > 0, mass, 1.0)
    centre = (w @ p) / safe[:, None]
    d = p[None] - centre[:, None]
    cov = np.einsum("fi,fia,fib->fab", w, d, d) / safe[:, None, None]
    hx, hy = cell
    cov = cov + np.diag([hx * hx, hy * hy]) / 12.0
    return centre, cov, mass


def line_taper(mid: np.ndarray, centres: np.ndarray, covs: np.ndarray, inner: float,
               outer: float) -> np.ndarray:
    """The line weight near faces, tau (S,) in [0, 1], of pieces with midpoints mid (S, 2).

    The distance of a piece from face k is measured in units of the face region's own ellipse:
    d_k = sqrt((x - c_k)^T (4 Sigma_k)^{-1} (x - c_k)) (`region_moments`), so d_k = 1 on the edge
    of the region and d_k = 2 one region radius outside it. Then
        tau = prod_k s((d_k - inner) / (outer - inner)),  s(x) = 3 x^2 - 2 x^3 on [0, 1]
    (0 below 0, 1 above 1): no weight up to `inner` region radii, full weight from `outer` on, a
    smooth ramp between. outer <= inner is the hard cut tau = prod_k [d_k >= inner]; inner = outer
    = 0 leaves every piece its weight (no taper).
    """
    x = np.asarray(mid, dtype=np.float64).reshape(-1, 2)
    tau = np.ones(len(x))
    if (inner <= 0 and outer <= 0) or not len(centres):
        return tau
    for c, cov in zip(np.asarray(centres).reshape(-1, 2), np.asarray(covs).reshape(-1, 2, 2)):
        d = x - c
        q = np.einsum("sa,ab,sb->s", d, np.linalg.inv(4.0 * cov), d)
        dist = np.sqrt(np.maximum(q, 0.0))
        if outer > inner:
            t = np.clip((dist - inner) / (outer - inner), 0.0, 1.0)
            tau *= t * t * (3.0 - 2.0 * t)
        else:
            tau *= (dist >= inner).astype(np.float64)
    return tau


def line_piece_weights(fd, cfg: Config, grid: np.ndarray) -> np.ndarray:
    """lambda_l tau nu (S,) for each line piece of a `FrameData`: tau the taper near its faces
    (`line_taper`, with cfg.line_taper_inner / line_taper_outer) and nu = u / max(l, 10^-3 u) with
    `normalise` (per unit of length, `piece_lengths`), else nu = 1."""
    w = np.full(fd.num_pieces, float(cfg.line))
    if not fd.num_pieces:
        return w
    if cfg.normalise:
        u = length_unit(cfg.height, cfg.width)
        w *= u / np.maximum(piece_lengths(fd.line_coef, cfg.cell), 1e-3 * u)
    if fd.num_faces and (cfg.line_taper_inner > 0 or cfg.line_taper_outer > 0):
        if fd.line_mid is None:
            raise ValueError("the line taper needs each piece's midpoint: this FrameData has no "
                             "line_mid (make it with frame_data or expand)")
        centre, cov, _ = region_moments(fd.face_member, grid, cfg.cell)
        w *= line_taper(fd.line_mid, centre, cov, cfg.line_taper_inner, cfg.line_taper_outer)
    return w


def _area_factor(cfg: Config) -> float:
    """h_x h_y / u^2: a vertex's share of the area, in units of u^2."""
    hx, hy = cfg.cell
    u = length_unit(cfg.height, cfg.width)
    return hx * hy / (u * u)


def face_vertex_weights(fd, cfg: Config) -> np.ndarray:
    """The face term's vertex weights (F, R, C): lambda_f w_k m_ki, times the vertex's area
    h_x h_y / u^2 with `normalise` (the term is then an integral over the face region)."""
    w = cfg.face * fd.face_weight[:, None, None] * fd.face_member
    return w * _area_factor(cfg) if cfg.normalise else w


def face_scale_weights(fd, cfg: Config) -> np.ndarray:
    """The scale term's weight (F,): lambda_f lambda_scale; with `normalise` times
    sum_i m_ki (h_x h_y / u^2) |u_i - u_bar_k|^2 (u the stereographic mesh), so that
    (a_k - 1)^2 is weighed as the displacement a scale error moves the face region by."""
    w = np.full(fd.num_faces, cfg.face * cfg.scale)
    if cfg.normalise and fd.num_faces:
        m = fd.face_member.reshape(fd.num_faces, -1)
        u = fd.stereo.reshape(-1, 2)
        d2 = np.sum((u[None] - fd.face_centre[:, None]) ** 2, axis=-1)
        w = w * np.sum(m * d2, axis=1) * _area_factor(cfg)
    return w


def temporal_weight(cfg: Config) -> float:
    """lambda_t per vertex: times the cell's area h_x h_y / u^2 with `normalise`."""
    return float(cfg.temporal) * (_area_factor(cfg) if cfg.normalise else 1.0)


def anchor_weight(cfg: Config) -> float:
    """lambda_0 per vertex (the anchor term, ours): times the cell's area h_x h_y / u^2 with
    `normalise`, as `temporal_weight`."""
    return float(cfg.anchor) * (_area_factor(cfg) if cfg.normalise else 1.0)


def accel_weight(cfg: Config) -> float:
    """lambda_a per vertex (the second-difference term, ours): times the cell's area
    h_x h_y / u^2 with `normalise`, exactly as `temporal_weight`."""
    return float(cfg.accel) * (_area_factor(cfg) if cfg.normalise else 1.0)
