"""The energy assembled as a sparse matrix: min ||A y - b||^2 over y = (X, theta) flattened.

An independent float64 implementation of the same terms as `_terms.py`, written row by row. It is
the reference the fast solver is checked against (a direct sparse solve) and the input of the
paper's own method, SciPy's LSMR (bench/solve.py). Needs SciPy.

With the exact border (`Config.border == "exact"`) Eq. boundary_cost has no rows and the fixed
border unknowns are eliminated: `free_columns` marks the others, and `direct_solve` solves the
normal equations over them only (the fixed ones stay 0).

The second-difference term (`Config.accel`, ours; `Block.alink`) has its rows where the block has
it: frames -1 and -2 are the held meshes `prev_x` and `prev2_x`, moved to the right-hand side.
The anchor term (`Config.anchor`, ours) is one row per vertex coordinate.
"""

from __future__ import annotations

import math

import numpy as np

from .._config import Config
from ..energy import Block, anchor_weight

__all__ = ["assemble", "paper_parameters", "unflatten", "free_columns", "direct_solve"]


def _exact(cfg: Config) -> bool:
    border = getattr(cfg, "border", "soft")
    if border not in ("exact", "soft"):
        raise ValueError(f"border must be 'exact' or 'soft', got {border!r}")
    return border == "exact"


def free_columns(block: Block, cfg: Config) -> np.ndarray:
    """(n,) bool: True for the unknowns of y that are free, False for the border unknowns the
    exact border fixes (x of the left and right columns, y of the top and bottom rows)."""
    T, R, C, _ = block.dstereo.shape
    F = block.fw.shape[1]
    fixed = np.zeros((T, R, C, 2), bool)
    if _exact(cfg):
        fixed[:, :, 0, 0] = fixed[:, :, -1, 0] = True
        fixed[:, 0, :, 1] = fixed[:, -1, :, 1] = True
    return np.concatenate([~fixed.ravel(), np.ones(T * F * 4, bool)])


def direct_solve(A, b: np.ndarray, free: np.ndarray | None = None) -> np.ndarray:
    """The minimiser of ||A y - b|| over the free unknowns (the others 0), by a sparse direct
    solve of the normal equations restricted to them (float64)."""
    import scipy.sparse.linalg as spl

    free = np.ones(A.shape[1], bool) if free is None else np.asarray(free, bool)
    Af = A[:, np.flatnonzero(free)]
    y = np.zeros(A.shape[1])
    y[free] = spl.spsolve((Af.T @ Af).tocsc(), Af.T @ b)
    return y


def unflatten(y: np.ndarray, block: Block):
    """Split a flat solution into X (T, R, C, 2) and theta (T, F, 4)."""
    T, R, C, _ = block.dstereo.shape
    F = block.fw.shape[1]
    n = T * R * C * 2
    return y[:n].reshape(T, R, C, 2), y[n:].reshape(T, F, 4)


def assemble(block: Block, cfg: Config):
    """Return (A, b) as a scipy.sparse CSR matrix and a vector, float64."""
    import scipy.sparse as sp

    g = {k: None if v is None else np.asarray(v, dtype=np.float64)
         for k, v in vars(block).items()}
    T, R, C, _ = g["dstereo"].shape
    F = g["fw"].shape[1]
    nX = T * R * C * 2
    vid = lambda t, r, c, d: ((t * R + r) * C + c) * 2 + d  # noqa: E731
    tid = lambda t, k, j: nX + (t * F + k) * 4 + j  # noqa: E731
    rows, cols, vals, rhs = [], [], [], []

    def row(entries, target=0.0):
        i = len(rhs)
        for col, v in entries:
            rows.append(i)
            cols.append(col)
            vals.append(v)
        rhs.append(target)

    grid = g["grid"]
    stereo = grid[None] + g["dstereo"]
    # face term (Eq. face_term): sqrt(fw) (p + X - S(u - ubar) - ubar - t) = 0
    for t in range(T):
        for k in range(F):
            cen = g["fcen"][t, k]
            for r in range(R):
                for c in range(C):
                    w = g["fw"][t, k, r, c]
                    if w <= 0:
                        continue
                    s = math.sqrt(w)
                    rx, ry = stereo[t, r, c] - cen
                    px, py = grid[r, c]
                    # x: X_x - (a rx + b ry + tx) = ubar_x - p_x
                    row([(vid(t, r, c, 0), s), (tid(t, k, 0), -s * rx), (tid(t, k, 1), -s * ry),
                         (tid(t, k, 2), -s)], s * (cen[0] - px))
                    # y: X_y - (-b rx + a ry + ty) = ubar_y - p_y
                    row([(vid(t, r, c, 1), s), (tid(t, k, 0), -s * ry), (tid(t, k, 1), s * rx),
                         (tid(t, k, 3), -s)], s * (cen[1] - py))
            # scale term and the pin of empty slots
            if g["fscale"][t, k] > 0:
                row([(tid(t, k, 0), math.sqrt(g["fscale"][t, k]))], math.sqrt(g["fscale"][t, k]))
            if g["fempty"][t, k] > 0:
                for j, ident in enumerate((1.0, 0.0, 0.0, 0.0)):
                    row([(tid(t, k, j), 1.0)], ident)
            # coherence
            wc = g["coh"][t, k]
            if wc > 0:
                for j, sc in enumerate((math.sqrt(2), math.sqrt(2), 1.0, 1.0)):
                    s = math.sqrt(wc) * sc
                    if t == 0:
                        row([(tid(0, k, j), s)], s * g["prev_theta"][k, j])
                    else:
                        row([(tid(t, k, j), s), (tid(t - 1, k, j), -s)])
    ws, we, wb = math.sqrt(2 * cfg.smooth), math.sqrt(2 * cfg.edge), math.sqrt(cfg.boundary)
    exact = _exact(cfg)  # the exact border: no Eq. boundary_cost rows (see `free_columns`)
    w0 = math.sqrt(anchor_weight(cfg))
    for t in range(T):
        for r in range(R):
            for c in range(C):
                for d in range(2):
                    if c + 1 < C:
                        row([(vid(t, r, c + 1, d), ws), (vid(t, r, c, d), -ws)])
                    if r + 1 < R:
                        row([(vid(t, r + 1, c, d), ws), (vid(t, r, c, d), -ws)])
                # edge bending: y across horizontal edges, x across vertical edges
                if c + 1 < C:
                    row([(vid(t, r, c + 1, 1), we), (vid(t, r, c, 1), -we)])
                if r + 1 < R:
                    row([(vid(t, r + 1, c, 0), we), (vid(t, r, c, 0), -we)])
                if c in (0, C - 1) and not exact:
                    row([(vid(t, r, c, 0), wb)])
                if r in (0, R - 1) and not exact:
                    row([(vid(t, r, c, 1), wb)])
                if w0 > 0:  # the anchor term (ours): sqrt(lambda_0) X = 0
                    for d in range(2):
                        row([(vid(t, r, c, d), w0)])
                # temporal
                wt = g["tlink"][t]
                if wt > 0:
                    s = math.sqrt(wt)
                    for d in range(2):
                        if t == 0:
                            row([(vid(0, r, c, d), s)], s * g["prev_x"][r, c, d])
                        else:
                            row([(vid(t, r, c, d), s), (vid(t - 1, r, c, d), -s)])
                # second differences (ours): X_t - 2 X_{t-1} + X_{t-2}, held frames on the rhs
                wa = 0.0 if g.get("alink") is None else g["alink"][t]
                if wa > 0:
                    s = math.sqrt(wa)
                    held = {-1: g["prev_x"], -2: g["prev2_x"]}
                    for d in range(2):
                        entries, target = [], 0.0
                        for f_, coef in ((t, 1.0), (t - 1, -2.0), (t - 2, 1.0)):
                            if f_ >= 0:
                                entries.append((vid(f_, r, c, d), s * coef))
                            else:
                                target -= s * coef * held[f_][r, c, d]
                        row(entries, target)
        # lines: n . (X_q k) = 0, one row per quad and line row
        rows_t = g["line_rows"][t]
        for r, c, k in zip(*np.nonzero(np.any(rows_t != 0, axis=-1))):
            gv = rows_t[r, c, k]
            corners = [(r, c), (r, c + 1), (r + 1, c), (r + 1, c + 1)]
            row([(vid(t, cr, cc, d), gv[2 * j + d]) for j, (cr, cc) in enumerate(corners)
                 for d in range(2)])
    n = nX + T * F * 4
    A = sp.csr_matrix((vals, (rows, cols)), shape=(len(rhs), n))
    return A, np.asarray(rhs)


def paper_parameters(A, b: np.ndarray, block: Block):
    """The same energy in the paper's similarity variables: Eq. face_term as printed, S_k u_i + t_k
    with u_i absolute, i.e. about the image origin. Returns (A Q, b - A h, Q, h).

    Ours are written about each face centre u_bar (`similarity_target`): t_ours = t_paper - u_bar
    + S u_bar, with S = [[a, b], [-b, a]]. That is the affine change of variables y_ours = Q y_paper
    + h, so ||A y_ours - b|| = ||A Q y_paper - (b - A h)|| is the very same function; only the
    columns of a and b now carry absolute stereographic positions (~500 px), as in the paper's own
    formulation. bench/solve.py runs LSMR on both.
    """
    import scipy.sparse as sp

    T, R, C, _ = block.dstereo.shape
    F = block.fw.shape[1]
    nX = T * R * C * 2
    cen = np.asarray(block.fcen, np.float64).reshape(-1, 2)
    rows, cols, vals = list(range(nX)), list(range(nX)), [1.0] * nX
    h = np.zeros(A.shape[1])
    for i, (ux, uy) in enumerate(cen):
        o = nX + 4 * i
        # a, b, t_x = t_px + a ux + b uy - ux, t_y = t_py - b ux + a uy - uy
        for r_, c_, v in ((0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0), (3, 3, 1.0), (2, 0, ux),
                          (2, 1, uy), (3, 0, uy), (3, 1, -ux)):
            rows.append(o + r_)
            cols.append(o + c_)
            vals.append(v)
        h[o + 2], h[o + 3] = -ux, -uy
    Q = sp.csr_matrix((vals, (rows, cols)), shape=(A.shape[1], A.shape[1]))
    return (A @ Q).tocsr(), b - A @ h, Q, h
