"""The exact inverse of H0, the face-free, line-free part of the vertex block of J^T J.

H0 is the smoothness, edge-bending, boundary, anchor and temporal terms. Per coordinate it is a
Kronecker sum of a row operator, a column operator and a time operator, so in the spatial
eigenbasis (two small dense eigendecompositions) it becomes one tridiagonal system in time per
spatial mode.

With the exact border (`Config.border == "exact"`) the fixed unknowns (x of the left and right
columns, y of the top and bottom rows) are eliminated: the column operator of x and the row
operator of y are taken on the inner points only (Dirichlet ends), and the two end points become
modes of their own on which the operator is the identity.

With the second-difference term (`Config.accel`, ours) the time operator of every mode is
pentadiagonal instead: mu + the lambda_t chain + the lambda_a second differences. It is factorised
as L D L^T with L unit lower-bidiagonal of bandwidth 2 (`_penta_factors`), still one forward and
one backward scan per solve. This was the preconditioner of every
solve before the multigrid (`_multigrid`); it is kept as a reference (bench/solve.py compares the
two) and as `make_preconditioner(..., kind="h0")`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._config import Config
from ..energy import anchor_weight

__all__ = ["H0Solve", "make_h0_solve", "spatial_eigs"]


def _path_laplacian(n: int, w: float) -> np.ndarray:
    L = np.zeros((n, n))
    for i in range(n - 1):
        L[i, i] += w
        L[i + 1, i + 1] += w
        L[i, i + 1] -= w
        L[i + 1, i] -= w
    return L


def _eigh_fixed_ends(A: np.ndarray, fixed: bool):
    """Eigenpairs of A, or with both end points fixed: A's inner block (Dirichlet ends) padded
    with zeros, and the two ends as unit vectors. Returns (values, vectors, free) with free 0 on
    the fixed modes."""
    n = A.shape[0]
    if not fixed or n <= 2:
        lam, Q = np.linalg.eigh(A)
        free = np.ones(n)
        if fixed:  # n <= 2: every point is an end
            lam, Q, free = np.ones(n), np.eye(n), np.zeros(n)
        return lam, Q, free
    lam_i, Q_i = np.linalg.eigh(A[1:-1, 1:-1])
    Q = np.zeros((n, n))
    Q[1:-1, : n - 2] = Q_i
    Q[0, n - 2] = 1.0
    Q[-1, n - 1] = 1.0
    lam = np.r_[lam_i, 1.0, 1.0]
    free = np.r_[np.ones(n - 2), 0.0, 0.0]
    return lam, Q, free


def spatial_eigs(cfg: Config):
    """Eigendecompositions of the per-coordinate row and column operators of H0 (float64).

    Returns (qr (2, R, R), qc (2, C, C), mu (R, C, 2), free (R, C, 2)): H0's spatial eigenvalue
    per mode and coordinate, and 0 on the modes of fixed border unknowns (identity there).
    """
    s, e = 2.0 * cfg.smooth, 2.0 * cfg.edge
    exact = getattr(cfg, "border", "soft") == "exact"
    b = 0.0 if exact else cfg.boundary
    R, C = cfg.rows, cfg.cols
    ends = lambda n: np.diag(np.r_[1.0, np.zeros(max(n - 2, 0)), 1.0][:n])  # noqa: E731
    # x: columns carry smoothness + boundary, rows carry smoothness + bending
    lcx, qcx, fcx = _eigh_fixed_ends(_path_laplacian(C, s) + b * ends(C), exact)
    lrx, qrx, frx = _eigh_fixed_ends(_path_laplacian(R, s + e), False)
    # y: columns carry smoothness + bending, rows carry smoothness + boundary
    lcy, qcy, fcy = _eigh_fixed_ends(_path_laplacian(C, s + e), False)
    lry, qry, fry = _eigh_fixed_ends(_path_laplacian(R, s) + b * ends(R), exact)
    free = np.stack([frx[:, None] * fcx[None, :], fry[:, None] * fcy[None, :]], axis=-1)
    mu = np.stack([lrx[:, None] + lcx[None, :], lry[:, None] + lcy[None, :]], axis=-1)
    mu = mu + anchor_weight(cfg)  # the anchor term (`Config.anchor`): lambda_0 times the identity
    mu = np.where(free > 0, mu, 1.0)
    return np.stack([qrx, qry]), np.stack([qcx, qcy]), mu, free


def _thomas_factors(mu, free, tlink, after_tlink=None):
    """Thomas factors of mu + lambda_t-chain for every spatial mode mu, (T, R, C, 2) each (the
    chain left out on the fixed modes); `after_tlink` (T,) the links to a frame held after."""
    tl_next = jnp.concatenate([tlink[1:], jnp.zeros_like(tlink[:1])])
    held = tl_next if after_tlink is None else tl_next + after_tlink  # on the diagonal only
    diag = mu[None] + (tlink + held)[:, None, None, None] * free[None]
    lower = (-tlink).at[0].set(0.0)[:, None, None, None] * free[None]
    upper = -tl_next[:, None, None, None] * free[None]

    def step(up_prev, x):
        d, lo, up = x
        piv = d - lo * up_prev
        up_s = up / piv
        return up_s, (piv, up_s)

    _, (pivot, upper_scaled) = jax.lax.scan(step, jnp.zeros_like(mu), (diag, lower, upper))
    return lower, pivot, upper_scaled


def _penta_factors(mu, free, tlink, after_tlink, bands):
    """L D L^T of mu + lambda_t chain + the second differences for every spatial mode mu:
    (l1, l2, d), (T, R, C, 2) each, with L[t, t-1] = l1[t], L[t, t-2] = l2[t], D = d. `bands` is
    (diagonal, coupling to t-1, coupling to t-2) of the second-difference term in time
    (`_normal.accel_bands`); the time operator is left out on the fixed modes."""
    tl_next = jnp.concatenate([tlink[1:], jnp.zeros_like(tlink[:1])])
    held = tl_next if after_tlink is None else tl_next + after_tlink
    adiag, ae, af = bands
    w = lambda a: a[:, None, None, None] * free[None]  # noqa: E731
    diag = mu[None] + w(tlink + held + adiag)
    e = w((-tlink).at[0].set(0.0) + ae)
    f = w(af)

    def step(carry, x):
        d1, d2, l1_prev = carry  # D[t-1], D[t-2], l1[t-1]
        dd, ee, ff = x
        l2 = ff / d2
        l1 = (ee - l2 * l1_prev * d2) / d1
        d = dd - l1 * l1 * d1 - l2 * l2 * d2
        return (d, d1, l1), (l1, l2, d)

    one, zero = jnp.ones_like(mu), jnp.zeros_like(mu)
    _, (l1, l2, d) = jax.lax.scan(step, (one, one, zero), (diag, e, f))
    return l1, l2, d


class H0Solve(eqx.Module):
    """H0^{-1} x, exactly: spatial eigenbasis, one tridiagonal solve in time per mode
    (pentadiagonal with the second-difference term: `l1`, `l2`, `dpiv` set, the others None).

    Worked coordinate-major, (2, T, R, C), so that the two spatial transforms each way are plain
    batched matrix products. With the exact border its input and output are masked.
    """

    qr: Float[Array, "2 R R"]  # row-operator eigenvectors, per coordinate
    qc: Float[Array, "2 C C"]
    lower: Float[Array, "T 2 R C"] | None  # the time operator's sub-diagonal, per mode
    pivot: Float[Array, "T 2 R C"] | None  # Thomas factors of (mu + time operator), per mode
    upper_scaled: Float[Array, "T 2 R C"] | None
    mask: Float[Array, "R C 2"]
    l1: Float[Array, "T 2 R C"] | None = None  # L D L^T of the pentadiagonal time operator
    l2: Float[Array, "T 2 R C"] | None = None
    dpiv: Float[Array, "T 2 R C"] | None = None

    def _penta(self, h):
        def forward(carry, x):
            y1, y2 = carry
            l1, l2, b = x
            y = b - l1 * y1 - l2 * y2
            return (y, y1), y

        def backward(carry, x):
            x1, x2 = carry
            z, l1n, l2nn = x
            v = z - l1n * x1 - l2nn * x2
            return (v, x1), v

        zero = jnp.zeros_like(h[0])
        _, y = jax.lax.scan(forward, (zero, zero), (self.l1, self.l2, h))
        nxt = lambda a, k: jnp.concatenate([a[k:], jnp.zeros_like(a[:k])], axis=0)  # noqa: E731
        _, sol = jax.lax.scan(backward, (zero, zero),
                              (y / self.dpiv, nxt(self.l1, 1), nxt(self.l2, 2)), reverse=True)
        return sol

    def __call__(self, rX):
        x = jnp.moveaxis(rX * self.mask, -1, 0)
        h = jnp.matmul(jnp.swapaxes(self.qr, 1, 2)[:, None], x)
        h = jnp.swapaxes(jnp.matmul(h, self.qc[:, None]), 0, 1)  # (T, 2, R, C)
        if self.l1 is not None:
            return self._finish(self._penta(h))

        def forward(y_prev, x):
            lo, piv, b = x
            y = (b - lo * y_prev) / piv
            return y, y

        def backward(x_next, x):
            y, up = x
            v = y - up * x_next
            return v, v

        zero = jnp.zeros_like(h[0])
        _, y = jax.lax.scan(forward, zero, (self.lower, self.pivot, h))
        _, sol = jax.lax.scan(backward, zero, (y, self.upper_scaled), reverse=True)
        return self._finish(sol)

    def _finish(self, sol):
        z = jnp.matmul(self.qr[:, None], jnp.swapaxes(sol, 0, 1))
        z = jnp.matmul(z, jnp.swapaxes(self.qc, 1, 2)[:, None])
        return jnp.moveaxis(z, 0, -1) * self.mask


def make_h0_solve(cfg: Config, tlink, mask, after_tlink=None, accel_bands=None) -> H0Solve:
    """The exact H0^{-1} of a block with temporal links `tlink` (T,), border mask (R, C, 2) and
    links `after_tlink` (T,) to a frame held after the block (None: none); `accel_bands` the
    second-difference term's three bands in time (`_normal.accel_bands`; None: no such term)."""
    qr, qc, mu, free = spatial_eigs(cfg)
    dt = tlink.dtype
    mv = lambda a: jnp.moveaxis(a, -1, 1)  # noqa: E731
    if accel_bands is not None:
        l1, l2, d = _penta_factors(jnp.asarray(mu, dt), jnp.asarray(free, dt), tlink,
                                   after_tlink, accel_bands)
        return H0Solve(qr=jnp.asarray(qr, dt), qc=jnp.asarray(qc, dt), lower=None, pivot=None,
                       upper_scaled=None, mask=mask, l1=mv(l1), l2=mv(l2), dpiv=mv(d))
    lower, pivot, upper_scaled = _thomas_factors(jnp.asarray(mu, dt), jnp.asarray(free, dt), tlink,
                                                 after_tlink)
    return H0Solve(qr=jnp.asarray(qr, dt), qc=jnp.asarray(qc, dt), lower=mv(lower),
                   pivot=mv(pivot), upper_scaled=mv(upper_scaled), mask=mask)
