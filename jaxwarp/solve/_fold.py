"""No folded quads: a mesh whose correction would fold is relaxed where it folds, or blended
toward the grid.

A quad folds when one of its corners' Jacobians, the cross product of the two edges that meet
there, turns non-positive: the warp then maps part of the frame twice and the render tears. An
extreme focal (a field of view of 150 degrees and more) makes the stereographic target itself
fold. `unfold` keeps every corner's Jacobian at least `margin` times its value on the grid, by
blending the displacement toward the grid with the largest t in [0, 1] that does: the grid never
folds, so some t always does, and each corner's Jacobian is a quadratic in t, so t is exact.

A fold is most often local: a few quads at the border where a head leaves or enters. Scaling the
whole frame's correction for them makes every face in the frame jump (that was sequential mode's
wobble: 3.8 px on one frame of a training scene). `relax` first smooths the displacement in
small steps on the folding quads' vertices only, in a neighbourhood that grows while the fold
stays, until every quad keeps the margin; `prevent_folds` does that and falls back on `unfold`
for what is left (the mesh of an extreme focal).
"""

from __future__ import annotations

import numpy as np

from ._multigrid import border_mask

__all__ = ["corner_jacobians", "unfold", "relax", "prevent_folds", "FOLD_MARGIN"]

FOLD_MARGIN = 0.05  # the smallest corner Jacobian kept, as a fraction of the grid's
RELAX_STEP = 0.05  # relax: the step toward the neighbours' mean per iteration
RELAX_ITERS = 200  # relax: the most iterations before `prevent_folds` scales the frame
RELAX_GROW = 40  # relax: the neighbourhood grows by one vertex every this many iterations


def _edges(V: np.ndarray):
    """The two edges at each corner of each quad, counter-clockwise on screen (y down):
    ((R-1, C-1, 4, 2), (R-1, C-1, 4, 2)); corners (0, 0), (0, 1), (1, 1), (1, 0)."""
    p00, p01 = V[:-1, :-1], V[:-1, 1:]
    p10, p11 = V[1:, :-1], V[1:, 1:]
    e1 = np.stack([p01 - p00, p11 - p01, p10 - p11, p00 - p10], axis=2)
    e2 = np.stack([p10 - p00, p00 - p01, p01 - p11, p11 - p10], axis=2)
    return e1, e2


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def corner_jacobians(V: np.ndarray) -> np.ndarray:
    """The Jacobian (edge cross product) at each corner of each quad of the mesh V (R, C, 2):
    (R-1, C-1, 4), positive for an unfolded quad (the grid's are hx * hy)."""
    e1, e2 = _edges(np.asarray(V, np.float64))
    return _cross(e1, e2)


def unfold(grid: np.ndarray, X: np.ndarray, margin: float = FOLD_MARGIN):
    """(X', t): X' = t X with the largest t in [0, 1] that keeps every corner Jacobian of
    grid + t X at least `margin` times the grid's (t = 1: X was fine and is returned as it is).

    Per corner, J(t) = c + b t + a t^2 with c = J(0) > 0; the answer is the smallest root of
    J(t) = margin c in (0, 1], over all corners.
    """
    grid = np.asarray(grid, np.float64)
    X = np.asarray(X, np.float64)
    g1, g2 = _edges(grid)
    d1, d2 = _edges(grid + X)
    d1, d2 = d1 - g1, d2 - g2
    c = _cross(g1, g2)
    c0 = (1.0 - margin) * c  # J(t) - margin c = c0 + b t + a t^2, positive at t = 0
    b = _cross(g1, d2) + _cross(d1, g2)
    a = _cross(d1, d2)
    t = min(1.0, float(np.min(_first_root(a, b, c0))))
    if t >= 1.0:
        return X, 1.0
    t = max(0.0, t * (1.0 - 1e-9))
    return t * X, t


def _first_root(a, b, c0):
    """The smallest positive root of c0 + b t + a t^2 (c0 > 0), inf where there is none."""
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - 4.0 * a * c0
        sq = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (b + np.where(b >= 0, sq, -sq))  # the stable pair of roots q / a, c0 / q
        r1 = np.where(a != 0, q / a, np.inf)
        r2 = np.where(q != 0, c0 / q, np.inf)
        real = disc >= 0
        pos = lambda r: np.where(real & np.isfinite(r) & (r > 0), r, np.inf)  # noqa: E731
        return np.minimum(pos(r1), pos(r2))


def _corners(q: np.ndarray) -> np.ndarray:
    """(R-1, C-1) quads -> (R, C) vertices: the corners of the marked quads."""
    v = np.zeros((q.shape[0] + 1, q.shape[1] + 1), bool)
    v[:-1, :-1] |= q
    v[1:, :-1] |= q
    v[:-1, 1:] |= q
    v[1:, 1:] |= q
    return v


def _dilate(v: np.ndarray, d: int) -> np.ndarray:
    for _ in range(d):
        w = v.copy()
        w[1:] |= v[:-1]
        w[:-1] |= v[1:]
        w[:, 1:] |= v[:, :-1]
        w[:, :-1] |= v[:, 1:]
        v = w
    return v


def _neighbour_mean(X: np.ndarray) -> np.ndarray:
    """The mean of each vertex's 4-neighbours (3 on the border, 2 at a corner)."""
    s = np.zeros_like(X)
    n = np.zeros(X.shape[:2] + (1,))
    s[1:] += X[:-1]
    n[1:] += 1
    s[:-1] += X[1:]
    n[:-1] += 1
    s[:, 1:] += X[:, :-1]
    n[:, 1:] += 1
    s[:, :-1] += X[:, 1:]
    n[:, :-1] += 1
    return s / n


def relax(grid: np.ndarray, X: np.ndarray, margin: float = FOLD_MARGIN,
          iters: int = RELAX_ITERS) -> tuple[np.ndarray, int]:
    """(X', k): X smoothed locally until every corner Jacobian of grid + X' is at least `margin`
    times the grid's; k the iterations it took (0: X did not fold and is returned as it is), -1
    if `iters` were not enough (X' is then the last iterate).

    Each iteration moves the free coordinates (a border vertex keeps its normal coordinate) of
    the folding quads' corners, and of their neighbours up to 1 + k // RELAX_GROW vertices away,
    RELAX_STEP of the way toward the mean of their 4-neighbours: small steps, so that the change
    is about the least that undoes the fold, and nothing far from the fold moves.
    """
    grid = np.asarray(grid, np.float64)
    X = np.array(X, np.float64)
    floor = margin * corner_jacobians(grid).min(axis=-1)
    free = border_mask(*X.shape[:2], exact=True) > 0  # a border vertex keeps its normal coordinate
    for k in range(iters):
        bad = corner_jacobians(grid + X).min(axis=-1) < floor
        if not bad.any():
            return X, k
        near = _dilate(_corners(bad), 1 + k // RELAX_GROW)
        X += RELAX_STEP * (_neighbour_mean(X) - X) * (near[..., None] & free)
    ok = not (corner_jacobians(grid + X).min(axis=-1) < floor).any()
    return X, iters if ok else -1


def prevent_folds(grid: np.ndarray, X: np.ndarray, margin: float = FOLD_MARGIN):
    """(X', strength, scaled): `relax`, then `unfold` for what relax left folded; strength =
    1 - max |X' - X| / max |X| (1: X did not fold; t for a frame scaled by t); scaled: True
    when relax was not enough and the frame was scaled toward the grid."""
    X = np.asarray(X, np.float64)
    Xr, k = relax(grid, X, margin)
    if k == 0:
        return X, 1.0, False
    Xu, t = unfold(grid, Xr, margin)
    top = float(np.abs(X).max())
    strength = 1.0 - float(np.abs(Xu - X).max()) / top if top > 0 else 1.0
    return Xu, min(max(strength, 0.0), 1.0 - 1e-12), t < 1.0
