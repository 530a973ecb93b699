"""Geometric multigrid for the vertex block of J^T J, as a symmetric preconditioner.

The vertex block A = S + T of the normal equations is a spatial 9-point stencil S of 2 x 2 blocks
per frame (smoothness, bending, boundary, lines and the face term's diagonal: `Stencil`) plus the
temporal chain T, lambda_t (x_t - x_{t-1}) per vertex. The lines (lambda_l 2048 on the default
mesh) and the faces are what the old preconditioner (`_h0`) left out; here they are in every level.

- Coarsening is in space only (every frame keeps its own mesh): about every other row and column
  (`axis_prolongation`), with bilinear interpolation P, down to at most `MAX_COARSE` unknowns per
  frame (65 x 49 -> 33 x 25 -> 17 x 13 -> 9 x 7 -> 5 x 4). The coarse spatial stencils are
  Galerkin, S_c = P^T S P, of the full stencil (faces and lines included), still 9-point with 2 x 2
  blocks (`galerkin_stencil`: a product along the columns, then one along the rows). The temporal
  term becomes (P^T P) (x) chain; its mass P^T P is lumped to a diagonal (row sums), so the
  temporal coupling stays per vertex (measured: no iteration lost against the consistent mass).
- The smoother is damped block Jacobi with time lines: per vertex, the block-tridiagonal system
  over all T frames (its 2 x 2 stencil centre plus the whole temporal chain) is solved exactly by
  a precomputed block Thomas factorisation. lambda_t (128 on the default mesh against ~1-6 per
  edge in space, and 4x more on every coarser level) is far too stiff for a pointwise smoother;
  in time lines it costs a forward and a backward scan.
  The damping omega per level is min(0.9, 1.6 / lambda) with lambda a power-iteration estimate of
  lambda_max(D^-1 S) for the spatial point-block Jacobi, which bounds the time-line smoother's
  (x^T (S + T) x / x^T (D + T) x <= max(lambda_max(D^-1 S), 1)). That keeps the smoother
  convergent (omega lambda_max < 2).
- The cycle: on the finest level additive, z = w omega D^-1 b + P V(P^T b) with w = `FINE_WEIGHT`,
  and below it multiplicative V(1,1)-cycles, V = pre-smooth, coarse correction, post-smooth. The
  additive finest level needs no product with the fine operator (the costly part of a V-cycle:
  the fine stencil is the largest array of the solve); it took 42 CG iterations where the full
  V(1,1) took 41 on bench/solve.py's default problem, at 0.6x the cost per application (on a
  rendered clip with detected lines 53 against 38). Both forms are symmetric positive definite:
  a sum of SPD terms, and a V-cycle with a convergent smoother and an exact coarsest solve.
- The coarsest level is solved exactly: dense blocks of every frame, block-tridiagonal in time,
  factorised by block Thomas.
- The exact border: the fixed coordinates (x of the left and right columns, y of the top and
  bottom rows) are masked out on every level (the coarse grid keeps the mesh's border rows and
  columns, so P maps free coarse unknowns to free fine ones and the masks are consistent).

Measured in bench/solve.py --preconditioners (1024x768, default preset, N = 30): 63 CG
iterations against H0's 99, but 1.9x H0's wall time (one cycle costs about 3x an H0 solve), so
H0 stays the default (`Config.preconditioner`). The iteration counts above (41-42) were measured
with the cycle's own error estimate as the stopping test, which underestimates the error 5-13x
(0.017-0.06 px left at tol 0.005 px on tests/test_solve_direct_reference.py's problems); the
solve now also checks the estimate through H0 (`_normal.Preconditioner.estimate`).

What this does not hold: a line the coarse grids miss (one between two coarse rows) can move as a
whole, rigidly along its normal, at almost no cost in the energy, and no coarse function can
represent that motion; those modes are what the remaining ~40 iterations are spent on (a test with
one deflation vector per line, from the segments, halved them; the `Block` does not know which
pieces form a line).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

__all__ = ["axis_prolongation", "Transfer", "MGLevel", "Coarsest", "Multigrid", "make_multigrid",
           "galerkin_stencil", "stencil_apply", "border_mask", "MAX_COARSE"]

# the 9-point offsets, the same order as `_normal._OFFSETS`
OFFSETS = ((0, 0), (0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (-1, -1), (1, -1), (-1, 1))
MAX_COARSE = 64  # the coarsest level has at most this many unknowns per frame (2 R C)
OMEGA = 0.9  # the Jacobi damping where the smoother allows it
POWER_STEPS = 10  # power iterations for each level's lambda_max
FINE_WEIGHT = 0.25  # the weight of the finest level's smoother in the additive form


def axis_prolongation(n: int) -> np.ndarray:
    """Linear interpolation (n, n_c) from about every other point of a line of n points.

    The coarse points are 0, 2, 4, ... and always the last one, so the mesh's border stays on
    the coarse mesh; for even n the last interval is 3 long, which keeps the Galerkin coarse
    operators 9-point. Lines of 3 points or fewer are not coarsened (the identity).
    """
    if n <= 3:
        return np.eye(n)
    idx = list(range(0, n, 2)) if n % 2 else list(range(0, n - 3, 2)) + [n - 1]
    P = np.zeros((n, len(idx)))
    for J, (a, b) in enumerate(zip(idx[:-1], idx[1:])):
        for i in range(a, b + 1):
            w = (i - a) / (b - a)
            P[i, J] = 1.0 - w
            P[i, J + 1] = w
    return P


@functools.lru_cache(maxsize=None)
def _axis_tables(n: int):
    """Gather tables of one axis' interpolation (numpy): each fine point from its (at most 2)
    coarse neighbours, and each coarse point from its (at most 5) fine ones (the transpose)."""

    def table(M, width):
        idx = np.zeros((M.shape[0], width), np.int32)
        w = np.zeros((M.shape[0], width), np.float64)
        for i, row in enumerate(M):
            nz = np.nonzero(row)[0]
            idx[i, :len(nz)] = nz
            w[i, :len(nz)] = row[nz]
        return idx, w

    P = axis_prolongation(n)
    return table(P, 2), table(P.T, 5)


def _apply_axis(x, table, axis):
    idx, w = table
    shape = [1] * x.ndim
    shape[axis] = -1
    out = 0.0
    for k in range(idx.shape[1]):
        if not np.any(w[:, k]):
            continue
        out = out + jnp.take(x, jnp.asarray(idx[:, k]), axis=axis) * jnp.asarray(
            w[:, k], x.dtype).reshape(shape)
    return out


class Transfer(eqx.Module):
    """Bilinear prolongation P and restriction P^T between a mesh of R x C vertices and the next
    coarser one, on arrays (..., R, C, 2) (rows and columns on axes -3 and -2)."""

    R: int = eqx.field(static=True)
    C: int = eqx.field(static=True)

    @staticmethod
    def make(R: int, C: int) -> "Transfer":
        return Transfer(R, C)

    @property
    def coarse_shape(self) -> tuple[int, int]:
        return axis_prolongation(self.R).shape[1], axis_prolongation(self.C).shape[1]

    def prolong(self, xc):
        x = _apply_axis(xc, _axis_tables(self.R)[0], xc.ndim - 3)
        return _apply_axis(x, _axis_tables(self.C)[0], xc.ndim - 2)

    def restrict(self, x):
        xc = _apply_axis(x, _axis_tables(self.R)[1], x.ndim - 3)
        return _apply_axis(xc, _axis_tables(self.C)[1], x.ndim - 2)


def _mv2(S, x):
    return jnp.stack([S[..., 0, 0] * x[..., 0] + S[..., 0, 1] * x[..., 1],
                      S[..., 1, 0] * x[..., 0] + S[..., 1, 1] * x[..., 1]], -1)


def stencil_apply(coef, x):
    """The 9-point stencil coef (9, T, R, C, 2, 2) applied to x (T, R, C, 2)."""
    R, C = x.shape[1:3]
    xp = jnp.pad(x, ((0, 0), (1, 1), (1, 1), (0, 0)))
    out = 0.0
    for j, (dr, dc) in enumerate(OFFSETS):
        out = out + _mv2(coef[j], xp[:, 1 + dr:1 + dr + R, 1 + dc:1 + dc + C])
    return out


@functools.lru_cache(maxsize=None)
def _galerkin_tables(n: int):
    """For the Galerkin product along one axis of n points: each coarse point's fine support
    f (n_c, S) and the weights q[O + 1, o + 1] (n_c, S) = P[f, J] P[f + o, J + O] of the fine
    offset o seen from coarse offset O (numpy, 0 where off the line). For odd n (every point of
    the default meshes) slot k of coarse point J is fine point 2 J + k - 1, so that the gathers
    are strided slices; `regular` says so."""
    P = axis_prolongation(n)
    nc = P.shape[1]
    regular = n % 2 == 1 and n > 3
    if regular:
        f = 2 * np.arange(nc)[:, None] + np.arange(3)[None, :] - 1
    else:
        supp = [np.nonzero(P[:, J])[0] for J in range(nc)]
        f = np.full((nc, max(len(z) for z in supp)), -1)
        for J, nz in enumerate(supp):
            f[J, :len(nz)] = nz
    q = np.zeros((3, 3) + f.shape)
    for J in range(nc):
        for k, i in enumerate(f[J]):
            if not 0 <= i < n:
                continue
            for O in (-1, 0, 1):
                for o in (-1, 0, 1):
                    if 0 <= i + o < n and 0 <= J + O < nc:
                        q[O + 1, o + 1, J, k] = P[i, J] * P[i + o, J + O]
    return f, q, regular


def _slots(src, f, k: int, regular: bool, axis: int):
    """src at the fine points f[:, k] along `axis` (0 outside): a strided slice when regular."""
    if regular:
        nc = f.shape[0]
        pad = [(0, 0)] * src.ndim
        pad[axis] = (1, 1)
        sl = [slice(None)] * src.ndim
        sl[axis] = slice(k, k + 2 * nc - 1, 2)
        return jnp.pad(src, pad)[tuple(sl)]
    return jnp.take(src, jnp.asarray(np.clip(f[:, k], 0, None)), axis=axis)


def _galerkin_axis(grid, axis: int):
    """One axis of P^T S P: grid[a][b] is the stencil's (T, R, C, 2, 2) block array of offset
    (a - 1, b - 1); the offsets along `axis` (0 rows, 1 columns) become coarse ones."""
    n = grid[1][1].shape[1 + axis]
    f, q, regular = _galerkin_tables(n)
    dt = grid[1][1].dtype
    shape = [1] * 5
    shape[1 + axis] = -1
    out = [[None] * 3 for _ in range(3)]
    for O in range(3):
        for other in range(3):
            acc = 0.0
            for o in range(3):
                src = grid[o][other] if axis == 0 else grid[other][o]
                for k in range(f.shape[1]):
                    w = q[O, o, :, k]
                    if not np.any(w):
                        continue
                    acc = acc + _slots(src, f, k, regular, 1 + axis) * jnp.asarray(
                        w, dt).reshape(shape)
            if axis == 0:
                out[O][other] = acc
            else:
                out[other][O] = acc
    return out


def galerkin_stencil(coef, tr: Transfer):
    """The 9-point stencil of P^T S P for the bilinear P of `tr` (P = P_r (x) P_c): one
    Galerkin product along the columns, then one along the rows, each a sum of gathers of the
    stencil's coefficient arrays weighted per coarse point."""
    del tr  # the sizes are the stencil's own
    grid = [[coef[OFFSETS.index((a - 1, b - 1))] for b in range(3)] for a in range(3)]
    grid = _galerkin_axis(_galerkin_axis(grid, 1), 0)
    return jnp.stack([grid[dr + 1][dc + 1] for dr, dc in OFFSETS])


def _inv2(M):
    a, b, c, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1]
    det = a * d - b * c
    return jnp.stack([jnp.stack([d, -b], -1), jnp.stack([-c, a], -1)], -2) / det[..., None, None]


def _masked_centre(centre, mask):
    """diag(m) B diag(m) + diag(1 - m) for 2 x 2 blocks B and masks m (..., 2)."""
    mm = mask[..., :, None] * mask[..., None, :]
    return centre * mm + jnp.eye(2, dtype=centre.dtype) * (1.0 - mask)[..., None, :]


class MGLevel(eqx.Module):
    """One level: the operator A x = m (S (m x) + mass chain(m x)) + (1 - m) x and its smoother.

    coef: the spatial stencil (9, T, R, C, 2, 2); mass: the lumped temporal mass per vertex
    (R, C) (1 on the finest mesh); tlink: lambda_t per link t-1 -> t; mask: 1 on free unknowns,
    0 on fixed ones (R, C, 2); pinv, gup: the time lines' block Thomas factors (T, R, C, 2, 2);
    omega: the Jacobi damping.
    """

    coef: Float[Array, "9 T R C 2 2"]
    mass: Float[Array, "R C"]
    tlink: Float[Array, " T"]
    mask: Float[Array, "R C 2"]
    pinv: Float[Array, "T R C 2 2"]
    gup: Float[Array, "T R C 2 2"]
    omega: Float[Array, ""]

    def link(self):
        """The masked off-diagonal of the time lines, -lambda_t m on link t-1 -> t: (T, R, C, 2)."""
        return -self.tlink[:, None, None, None] * self.mass[None, :, :, None] * self.mask[None]

    def apply(self, x):
        m = self.mask
        xm = x * m
        d = self.tlink[:, None, None, None] * (
            xm - jnp.concatenate([jnp.zeros_like(xm[:1]), xm[:-1]], axis=0))
        chain = d - jnp.concatenate([d[1:], jnp.zeros_like(d[:1])], axis=0)
        out = stencil_apply(self.coef, xm) + self.mass[..., None] * chain
        return out * m + x * (1.0 - m)

    def line_solve(self, b):
        """The time lines' block-tridiagonal systems solved exactly (forward and back scans)."""
        e = self.link()

        def fwd(y_prev, xs):
            pinv, e_t, b_t = xs
            y = _mv2(pinv, b_t - e_t * y_prev)
            return y, y

        def bwd(x_next, xs):
            y, g = xs
            x = y - _mv2(g, x_next)
            return x, x

        _, y = jax.lax.scan(fwd, jnp.zeros_like(b[0]), (self.pinv, e, b))
        _, x = jax.lax.scan(bwd, jnp.zeros_like(b[0]), (y, self.gup), reverse=True)
        return x

    def smooth(self, b, x=None):
        """One damped time-line Jacobi step x + omega D^-1 (b - A x) (x = 0 when None)."""
        r = b if x is None else b - self.apply(x)
        z = self.omega * self.line_solve(r)
        return z if x is None else x + z


def _line_factors(coef, mass, tlink, mask):
    """Block Thomas factors of the time lines: per vertex, diagonal blocks D_t = centre of the
    stencil + (lambda_t + lambda_{t+1}) m, off-diagonal -lambda_t m (masked)."""
    tl_next = jnp.concatenate([tlink[1:], jnp.zeros_like(tlink[:1])])
    eye = jnp.eye(2, dtype=coef.dtype)
    diag = coef[0] + ((tlink + tl_next)[:, None, None] * mass[None])[..., None, None] * eye
    diag = _masked_centre(diag, mask[None])
    e = -tlink[:, None, None, None] * mass[None, :, :, None] * mask[None]  # (T, R, C, 2)
    e_next = jnp.concatenate([e[1:], jnp.zeros_like(e[:1])], axis=0)

    def step(pinv_prev, xs):
        d, e_t, e_n = xs
        # P_t = D_t - E_t P_{t-1}^{-1} E_t with E_t = diag(e_t)
        p = d - e_t[..., :, None] * pinv_prev * e_t[..., None, :]
        pinv = _inv2(p)
        return pinv, (pinv, pinv * e_n[..., None, :])

    zero = jnp.zeros_like(diag[0])
    _, (pinv, gup) = jax.lax.scan(step, zero, (diag, e, e_next))
    return pinv, gup


def _mm2(A, B):
    """Batched 2 x 2 matrix products as elementwise ops."""
    return jnp.stack([jnp.stack([A[..., i, 0] * B[..., 0, j] + A[..., i, 1] * B[..., 1, j]
                                 for j in range(2)], -1) for i in range(2)], -2)


def _inv_sqrt2(M):
    """M^{-1/2} of SPD 2 x 2 blocks: sqrt(M) = (M + sqrt(det) I) / sqrt(tr + 2 sqrt(det))."""
    det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    sd = jnp.sqrt(jnp.maximum(det, 0.0))
    t = jnp.sqrt(jnp.maximum(M[..., 0, 0] + M[..., 1, 1] + 2.0 * sd, 1e-30))
    root = (M + sd[..., None, None] * jnp.eye(2, dtype=M.dtype)) / t[..., None, None]
    return _inv2(root)


def _shift_rc(x, dr, dc):
    """y[:, r, c] = x[:, r + dr, c + dc] (zero off the mesh) for x (T, R, C, ...)."""
    R, C = x.shape[1:3]
    pad = [(0, 0), (1, 1), (1, 1)] + [(0, 0)] * (x.ndim - 3)
    return jnp.pad(x, pad)[:, 1 + dr:1 + dr + R, 1 + dc:1 + dc + C]


def _omega(coef, mask, steps: int = POWER_STEPS):
    """min(OMEGA, 1.6 / lambda), lambda a power-iteration estimate of lambda_max(D^-1 S) for the
    spatial point-block Jacobi (masked), which bounds the time-line smoother's.

    Power iteration approaches lambda_max from below; the margin 1.6 < 2 holds while the estimate
    is within 20 % of it (after `POWER_STEPS` steps it is within 1 % on the meshes measured in
    bench/solve.py). Rigorous bounds (row sums, block Gershgorin) were 1.5-4x too large on meshes
    with oblique lines, where lambda_max is close to its limit 4 (a line piece couples 4 corners),
    and damped the smoother to nothing.
    """
    T, R, C = coef.shape[1:4]
    centre = _masked_centre(coef[0], mask[None])
    dinv = jax.lax.optimization_barrier(_inv2(centre))  # materialised once
    op = lambda x: stencil_apply(coef, x * mask) * mask + x * (1.0 - mask)  # noqa: E731
    start = np.random.default_rng(0).standard_normal((R, C, 2))
    v = jnp.broadcast_to(jnp.asarray(start, coef.dtype), (T, R, C, 2)) * mask

    def body(_, v):
        w = _mv2(dinv, op(v))
        return w / jnp.sqrt(jnp.maximum(jnp.vdot(w, w), 1e-30))

    v = jax.lax.fori_loop(0, steps, body, v)
    lam = jnp.vdot(v, op(v)) / jnp.maximum(jnp.vdot(v, _mv2(centre, v)), 1e-30)
    return jnp.minimum(OMEGA, 1.6 / jnp.maximum(lam, 1e-6)).astype(coef.dtype)


def make_level(coef, mass, tlink, mask) -> MGLevel:
    pinv, gup = _line_factors(coef, mass, tlink, mask)
    return MGLevel(coef=coef, mass=mass, tlink=tlink, mask=mask, pinv=pinv, gup=gup,
                   omega=_omega(coef, mask))


class Coarsest(eqx.Module):
    """The coarsest level solved exactly: the dense n x n blocks (n = 2 R C) of every frame,
    block-tridiagonal in time, factorised by block Thomas (pinv (T, n, n), gup (T, n, n))."""

    pinv: Float[Array, "T n n"]
    gup: Float[Array, "T n n"]
    e: Float[Array, "T n"]

    def solve(self, b):
        T, R, C, _ = b.shape
        bf = b.reshape(T, -1)

        def fwd(y_prev, xs):
            pinv, e_t, b_t = xs
            y = pinv @ (b_t - e_t * y_prev)
            return y, y

        def bwd(x_next, xs):
            y, g = xs
            x = y - g @ x_next
            return x, x

        _, y = jax.lax.scan(fwd, jnp.zeros_like(bf[0]), (self.pinv, self.e, bf))
        _, x = jax.lax.scan(bwd, jnp.zeros_like(bf[0]), (y, self.gup), reverse=True)
        return x.reshape(b.shape)


def _dense_frames(coef):
    """The stencil as dense (T, n, n) matrices, n = 2 R C, unknown order (r, c, coordinate)."""
    T, R, C = coef.shape[1:4]
    n = 2 * R * C
    rows, cols, src = [], [], []
    for j, (dr, dc) in enumerate(OFFSETS):
        for r in range(R):
            for c in range(C):
                r2, c2 = r + dr, c + dc
                if not (0 <= r2 < R and 0 <= c2 < C):
                    continue
                for e in range(2):
                    for d in range(2):
                        rows.append(2 * (r * C + c) + e)
                        cols.append(2 * (r2 * C + c2) + d)
                        src.append((((j * R + r) * C + c) * 2 + e) * 2 + d)
    flat = jnp.moveaxis(coef, 1, 0).reshape(T, -1)
    vals = flat[:, np.asarray(src)]
    return jnp.zeros((T, n, n), coef.dtype).at[:, np.asarray(rows), np.asarray(cols)].add(vals)


def make_coarsest(coef, mass, tlink, mask) -> Coarsest:
    n = coef[0, 0].size // 2
    Dn = _dense_frames(coef)
    m = mask.reshape(-1)
    mv = jnp.repeat(mass.reshape(-1), 2)
    tl_next = jnp.concatenate([tlink[1:], jnp.zeros_like(tlink[:1])])
    Dn = Dn + jax.vmap(jnp.diag)((tlink + tl_next)[:, None] * mv[None])
    Dn = Dn * (m[:, None] * m[None, :]) + jnp.diag(1.0 - m)
    e = -tlink[:, None] * mv[None] * m[None]  # (T, n)
    e_next = jnp.concatenate([e[1:], jnp.zeros_like(e[:1])], axis=0)

    def step(pinv_prev, xs):
        d, e_t, e_n = xs
        pinv = jnp.linalg.inv(d - e_t[:, None] * pinv_prev * e_t[None, :])
        return pinv, (pinv, pinv * e_n[None, :])

    _, (pinv, gup) = jax.lax.scan(step, jnp.zeros((n, n), coef.dtype), (Dn, e, e_next))
    return Coarsest(pinv=pinv, gup=gup, e=e)


class Multigrid(eqx.Module):
    """The multigrid preconditioner: levels[0] is the mesh itself; transfers[l] goes from level l
    to l + 1; the first `additive_levels` levels are additive (smoother weight `fine_weight`), the
    rest V(1,1)-cycles; the coarsest level is solved exactly. Symmetric positive definite on the
    free unknowns (see the module doc)."""

    levels: tuple
    transfers: tuple
    coarsest: Coarsest
    masks: tuple  # the border mask of every level, the coarsest last
    fine_weight: float = eqx.field(static=True, default=0.0)  # the additive levels' weight
    additive_levels: int = eqx.field(static=True, default=0)  # the finest levels made additive

    def cycle(self, b, l: int = 0):
        """The cycle from level l for a masked right-hand side b."""
        if l == len(self.levels):
            return self.coarsest.solve(b)
        lv, tr = self.levels[l], self.transfers[l]
        if l < self.additive_levels:
            z = self.fine_weight * lv.smooth(b)
            return z + tr.prolong(self.cycle(tr.restrict(b) * self.masks[l + 1], l + 1))
        x = lv.smooth(b)
        # the restricted residual is masked: a fixed coarse unknown gets nothing, so the
        # correction P e_c leaves the fixed fine unknowns (and their free neighbours) alone
        rc = tr.restrict(b - lv.apply(x)) * self.masks[l + 1]
        x = x + tr.prolong(self.cycle(rc, l + 1))
        return lv.smooth(b, x)

    def __call__(self, b):
        return self.cycle(b * self.masks[0]) * self.masks[0]


def border_mask(R: int, C: int, exact: bool) -> np.ndarray:
    """1 on free unknowns, 0 on fixed ones (R, C, 2): with the exact border the x of the left and
    right columns and the y of the top and bottom rows are fixed."""
    m = np.ones((R, C, 2), np.float32)
    if exact:
        m[:, 0, 0] = m[:, -1, 0] = 0.0
        m[0, :, 1] = m[-1, :, 1] = 0.0
    return m


def make_multigrid(coef, tlink, exact_border: bool, fine_weight: float = FINE_WEIGHT,
                   additive_levels: int = 0) -> Multigrid:
    """The multigrid of the vertex operator S + lambda_t chain, with S the stencil `coef`
    (9, T, R, C, 2, 2) (faces' diagonal and lines included) and `tlink` (T,) the temporal links."""
    T, R, C = coef.shape[1:4]
    dt = coef.dtype
    # every level's stencil is materialised once: otherwise XLA fuses its (costly) computation
    # into each of its many consumers and recomputes it there (10x the setup)
    barrier = jax.lax.optimization_barrier
    coef = barrier(coef)
    mask = jnp.asarray(border_mask(R, C, exact_border), dt)
    mass = jnp.ones((R, C), dt)
    levels, transfers, masks = [], [], [mask]
    while 2 * R * C > MAX_COARSE:
        tr = Transfer.make(R, C)
        Rc, Cc = tr.coarse_shape
        if (Rc, Cc) == (R, C):
            break
        levels.append(make_level(coef, mass, tlink, mask))
        transfers.append(tr)
        coef = barrier(galerkin_stencil(coef, tr))
        # the lumped Galerkin mass: P^T diag(m) P 1 = P^T m, since P 1 = 1
        mass = tr.restrict(jnp.broadcast_to(mass[None, ..., None], (1, R, C, 2)))[0, ..., 0]
        R, C = Rc, Cc
        mask = jnp.asarray(border_mask(R, C, exact_border), dt)
        masks.append(mask)
    return Multigrid(levels=tuple(levels), transfers=tuple(transfers),
                     coarsest=make_coarsest(coef, mass, tlink, mask), masks=tuple(masks),
                     fine_weight=float(fine_weight), additive_levels=int(additive_levels))
