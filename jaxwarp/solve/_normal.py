"""The normal-equations operator J^T J of the energy as a fused stencil, and its preconditioner.

`normal_mv` applies J^T J to (X, theta): its spatial part (smoothness, bending, boundary, anchor,
lines and the face diagonal) is a 9-point stencil of 2 x 2 blocks (`Stencil`), built once per
solve and applied with shifted-array arithmetic; the face term's coupling to the similarities
works in small windows around each face region (`face_window`: a gather and a small
scatter-add). That is what makes a matrix-free CG fast on a CPU.
tests/test_solve_normal_operator.py proves it equal to J^T J taken from the residual functions
by jax.linearize / jax.linear_transpose.

The preconditioner (`Preconditioner`) is a block LDL^T factorisation of J^T J: the similarities
are eliminated exactly per face and frame (their 4 x 4 blocks), and the vertex block is inverted
approximately by one of (`Config.preconditioner`): "h0", the exact inverse of its face-free,
line-free part H0 (`_h0`; the default), or "mg", one multigrid V-cycle with the line term and the
face term's diagonal in it (`_multigrid`): fewer CG iterations, but each costs about 3x more, so
the solve is slower in wall time (bench/solve.py --preconditioners). With "mg" the stopping test
also checks the error estimated through H0 (`Preconditioner.estimate`): the cycle alone
underestimates the error on the modes it does not hold.

With the exact border (`Config.border == "exact"`) the fixed border unknowns are masked out of the
preconditioner's input and output; a CG started on the constraint then never leaves it.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._config import Config
from ..energy import Block, anchor_weight
from ._h0 import make_h0_solve
from ._multigrid import border_mask, make_multigrid

__all__ = ["FaceGeometry", "face_rel", "face_window", "Stencil", "stencil", "stencil_mv", "normal_mv",
           "Preconditioner", "make_preconditioner", "exact_border", "free_mask", "theta_blocks",
           "accel_mv", "accel_bands", "accel_chain", "MG_ACCEL_CHAIN"]

BORDERS = ("exact", "soft")


def exact_border(cfg: Config) -> bool:
    """Whether `cfg.border` asks for the exact border; a ValueError names a bad value."""
    border = getattr(cfg, "border", "soft")
    if border not in BORDERS:
        raise ValueError(f"border must be one of {BORDERS}, got {border!r}")
    return border == "exact"


def free_mask(cfg: Config, dtype=jnp.float32):
    """1 on the free vertex unknowns, 0 on those the exact border fixes: (R, C, 2)."""
    return jnp.asarray(border_mask(cfg.rows, cfg.cols, exact_border(cfg)), dtype)


def _edge_weights(cfg: Config, dtype):
    """Per-coordinate weights on horizontal and vertical edges from E_s and E_e (double sums)."""
    s, e = 2.0 * cfg.smooth, 2.0 * cfg.edge
    horiz = jnp.array([s, s + e], dtype)  # x: smoothness; y: smoothness + bending
    vert = jnp.array([s + e, s], dtype)
    return horiz, vert


def _boundary_mask(cfg: Config, dtype):
    """lambda_b on the unknowns of Eq. boundary_cost; nothing with the exact border, which fixes
    those unknowns instead."""
    m = np.zeros((cfg.rows, cfg.cols, 2))
    if exact_border(cfg):
        return jnp.asarray(m, dtype)
    m[:, 0, 0] = m[:, -1, 0] = 1.0
    m[0, :, 1] = m[-1, :, 1] = 1.0
    return jnp.asarray(cfg.boundary * m, dtype)


class FaceGeometry(eqx.Module):
    """What the face term's part of J^T J needs, computed once per solve.

    A face region covers a few per cent of the mesh, so each slot's data is kept in a window of
    wr x wc vertices at (r0, c0) (the whole mesh when no window is given):
    rx, ry: u_i - u_bar_k per slot, (T, F, wr, wc); fw: the weights lambda_f w_k m_ki;
    fw_sum: sum_k fw over the whole mesh, (T, R, C); gram: sum_i fw A_i^T A_i, (T, F, 4, 4), with
    A_i = [[rx, ry, 1, 0], [ry, -rx, 0, 1]] the similarity's Jacobian at vertex i.
    """

    rx: Float[Array, "T F wr wc"]
    ry: Float[Array, "T F wr wc"]
    fw: Float[Array, "T F wr wc"]
    r0: Int[Array, "T F"]
    c0: Int[Array, "T F"]
    fw_sum: Float[Array, "T R C"]
    gram: Float[Array, "T F 4 4"]
    full: bool = eqx.field(static=True)


def _bucket_up(n: int, cap: int) -> int:
    """n rounded up to a quarter, a half or all of cap: three window sizes per axis at most, so
    that a face growing across the frame costs two compiles at most."""
    for level in (-(-cap // 4), -(-cap // 2), cap):
        if n <= level:
            return level
    return cap


def face_window(block: Block) -> tuple[int, int]:
    """The static window (wr, wc) that holds every face region of a block (host side)."""
    nz = np.asarray(block.fw) > 0
    R, C = nz.shape[2:]
    if not nz.any():
        return _bucket_up(1, R), _bucket_up(1, C)
    rows = nz.any(axis=3)  # (T, F, R)
    cols = nz.any(axis=2)
    ext = lambda m, n: int(max(  # noqa: E731
        (np.nonzero(v)[0][-1] - np.nonzero(v)[0][0] + 1) if v.any() else 0
        for v in m.reshape(-1, n)))
    return _bucket_up(ext(rows, R), R), _bucket_up(ext(cols, C), C)


def _windows(a, r0, c0, wr, wc):
    """Crop a (T, R, C, ...) array to the (T, F, wr, wc, ...) windows at (r0, c0)."""
    tail = a.shape[3:]

    def one(x, r, c):
        zero = (jnp.zeros((), r.dtype),) * len(tail)
        return jax.lax.dynamic_slice(x, (r, c) + zero, (wr, wc) + tail)

    return jax.vmap(lambda x, rs, cs: jax.vmap(lambda r, c: one(x, r, c))(rs, cs))(a, r0, c0)


def face_rel(block: Block, window: tuple[int, int] | None = None) -> FaceGeometry:
    """The `FaceGeometry` of a block, in windows of `window` = (wr, wc) vertices
    (`face_window(block)`), or over the whole mesh when None."""
    T, F, R, C = block.fw.shape
    stereo = block.grid + block.dstereo  # (T, R, C, 2)
    full = window is None or tuple(window) == (R, C)
    if full:
        wr, wc = R, C
        r0 = c0 = jnp.zeros((T, F), jnp.int32)
        w = block.fw
        u = jnp.broadcast_to(stereo[:, None], (T, F, R, C, 2))
    else:
        wr, wc = window
        # each window starts at its region's first row / column, moved in to fit the mesh
        first = lambda m: jnp.argmax(m, axis=-1).astype(jnp.int32)  # noqa: E731
        r0 = jnp.minimum(first(jnp.any(block.fw > 0, axis=3)), R - wr)
        c0 = jnp.minimum(first(jnp.any(block.fw > 0, axis=2)), C - wc)
        w = jax.vmap(lambda x, rs, cs: jax.vmap(
            lambda x1, r, c: jax.lax.dynamic_slice(x1, (r, c), (wr, wc)))(x, rs, cs))(
            block.fw, r0, c0)
        u = _windows(stereo, r0, c0, wr, wc)
    rel = u - block.fcen[:, :, None, None, :]
    rx, ry = rel[..., 0], rel[..., 1]
    ax = (2, 3)
    s_rr = jnp.sum(w * (rx * rx + ry * ry), axis=ax)
    s_x = jnp.sum(w * rx, axis=ax)
    s_y = jnp.sum(w * ry, axis=ax)
    s_1 = jnp.sum(w, axis=ax)
    z = jnp.zeros_like(s_1)
    gram = jnp.stack([
        jnp.stack([s_rr, z, s_x, s_y], -1),
        jnp.stack([z, s_rr, s_y, -s_x], -1),
        jnp.stack([s_x, s_y, s_1, z], -1),
        jnp.stack([s_y, -s_x, z, s_1], -1),
    ], -2)
    return FaceGeometry(rx=rx, ry=ry, fw=w, r0=r0, c0=c0, fw_sum=jnp.sum(block.fw, axis=1),
                        gram=gram, full=full)


def _face_force(theta, g: FaceGeometry):
    """sum_k fw_k A_i theta_k: the pull of the similarities on the vertices, (T, R, C, 2)."""
    a, b, tx, ty = (theta[..., j][:, :, None, None] for j in range(4))
    fx = g.fw * (a * g.rx + b * g.ry + tx)
    fy = g.fw * (-b * g.rx + a * g.ry + ty)
    f = jnp.stack([fx, fy], axis=-1)  # (T, F, wr, wc, 2)
    if g.full:
        return jnp.sum(f, axis=1)
    T, F, wr, wc, _ = f.shape
    R, C = g.fw_sum.shape[1:]
    t = jnp.broadcast_to(jnp.arange(T)[:, None, None, None], (T, F, wr, wc))
    r = g.r0[..., None, None] + jnp.arange(wr)[:, None]
    c = g.c0[..., None, None] + jnp.arange(wc)[None, :]
    return jnp.zeros((T, R, C, 2), f.dtype).at[t, r, c].add(f)


def _face_moment(X, g: FaceGeometry):
    """sum_i fw_k A_i^T X_i: the vertices' pull on each similarity, (T, F, 4)."""
    if g.full:
        Xw = X[:, None]
    else:
        Xw = _windows(X, g.r0, g.c0, g.fw.shape[2], g.fw.shape[3])
    ex = g.fw * Xw[..., 0]
    ey = g.fw * Xw[..., 1]
    ax = (2, 3)
    return jnp.stack([
        jnp.sum(g.rx * ex + g.ry * ey, axis=ax), jnp.sum(g.ry * ex - g.rx * ey, axis=ax),
        jnp.sum(ex, axis=ax), jnp.sum(ey, axis=ax),
    ], axis=-1)


def _small_mv(M, v):
    """Batched 4x4 times 4-vector as elementwise ops."""
    return jnp.stack([sum(M[..., i, j] * v[..., j] for j in range(4)) for i in range(4)], -1)


_COH = np.array([2.0, 2.0, 1.0, 1.0])


_OFFSETS = ((0, 0), (0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (-1, -1), (1, -1), (-1, 1))


class Stencil(eqx.Module):
    """The spatial part of J^T J on the vertices as a 9-point stencil of 2 x 2 blocks.

    It gathers, per frame, everything that couples a vertex to itself and to its 8 neighbours:
    smoothness, edge bending, boundary, the face term's diagonal sum_k fw_k and the line term.
    `coef[j, t, r, c]` is the 2 x 2 block from vertex (r, c) + `_OFFSETS[j]` to vertex (r, c) of
    frame t (zero where the neighbour is off the mesh). Reading one stencil per product instead of
    the line rows of every quad, as nine aligned arrays, lets XLA make the product one loop.
    """

    coef: Float[Array, "9 T R C 2 2"]


def _pad_rc(v, rpad, cpad):
    pad = [(0, 0)] * v.ndim
    pad[1], pad[2] = rpad, cpad
    return jnp.pad(v, pad)


def stencil(block: Block, cfg: Config, rel: FaceGeometry) -> Stencil:
    """The `Stencil` of a block: the line rows' Gram matrices per quad, scattered to vertex pairs,
    plus the smoothness, bending, boundary and face-diagonal terms."""
    L = block.line_rows  # (T, Rq, Cq, K, 8), corner order (0,0), (0,1), (1,0), (1,1)
    dt = L.dtype
    # the Gram matrix sum_k g_k g_k^T of every quad, entry by entry from the rows laid out
    # planar (K, 8, T, Rq, Cq): elementwise products XLA fuses (a batched 8 x 8 einsum is 4x slower)
    P = jnp.moveaxis(L, (-2, -1), (0, 1))
    gram = {}

    def g(i, j):
        i, j = min(i, j), max(i, j)
        if (i, j) not in gram:
            gram[i, j] = sum(P[k, i] * P[k, j] for k in range(P.shape[0]))
        return gram[i, j]

    def blk(a, b):  # the 2 x 2 block of corners a, b: (T, Rq, Cq, 2, 2)
        return jnp.stack([jnp.stack([g(2 * a + p, 2 * b + q) for q in range(2)], -1)
                          for p in range(2)], -2)

    # self blocks: each vertex is one corner of up to four quads
    s00 = (_pad_rc(blk(0, 0), (0, 1), (0, 1)) + _pad_rc(blk(1, 1), (0, 1), (1, 0))
           + _pad_rc(blk(2, 2), (1, 0), (0, 1)) + _pad_rc(blk(3, 3), (1, 0), (1, 0)))
    # horizontal pairs (r, c)-(r, c+1): the quad below the edge (corners 0-1) and above (2-3)
    s01 = _pad_rc(blk(0, 1), (0, 1), (0, 0)) + _pad_rc(blk(2, 3), (1, 0), (0, 0))
    # vertical pairs (r, c)-(r+1, c): the quad right of the edge (0-2) and left of it (1-3)
    s10 = _pad_rc(blk(0, 2), (0, 0), (0, 1)) + _pad_rc(blk(1, 3), (0, 0), (1, 0))
    s11 = blk(0, 3)  # (r, c)-(r+1, c+1) in quad (r, c)
    s1m = blk(1, 2)  # (r, c+1)-(r+1, c) in quad (r, c)
    # smoothness + bending on the edges, per coordinate: -w on the pair, +w on both selves
    wh, wv = _edge_weights(cfg, dt)
    eye = jnp.eye(2, dtype=dt)
    s01 = s01 - wh[:, None] * eye
    s10 = s10 - wv[:, None] * eye
    R, C = cfg.rows, cfg.cols
    deg_h = np.zeros((R, C))
    deg_h[:, :-1] += 1
    deg_h[:, 1:] += 1
    deg_v = np.zeros((R, C))
    deg_v[:-1] += 1
    deg_v[1:] += 1
    diag = (jnp.asarray(deg_h, dt)[..., None] * wh + jnp.asarray(deg_v, dt)[..., None] * wv
            + _boundary_mask(cfg, dt) + anchor_weight(cfg))  # (R, C, 2); the anchor: every vertex
    diag = diag[None] + rel.fw_sum[..., None]
    s00 = s00 + diag[..., None] * eye
    tr = lambda A: jnp.swapaxes(A, -1, -2)  # noqa: E731
    # row (r, c) of J^T J: the block to (r, c) + offset; forward pairs as stored, backward ones
    # as the transposes of the pair's block stored at the neighbour
    coef = {
        (0, 0): s00,
        (0, 1): _pad_rc(s01, (0, 0), (0, 1)), (0, -1): _pad_rc(tr(s01), (0, 0), (1, 0)),
        (1, 0): _pad_rc(s10, (0, 1), (0, 0)), (-1, 0): _pad_rc(tr(s10), (1, 0), (0, 0)),
        (1, 1): _pad_rc(s11, (0, 1), (0, 1)), (-1, -1): _pad_rc(tr(s11), (1, 0), (1, 0)),
        # s1m[r, c] couples (r, c+1) with (r+1, c)
        (1, -1): _pad_rc(s1m, (0, 1), (1, 0)), (-1, 1): _pad_rc(tr(s1m), (1, 0), (0, 1)),
    }
    return Stencil(coef=jnp.stack([coef[o] for o in _OFFSETS]))


def _mv2(S, x):
    """Batched 2 x 2 blocks times 2-vectors, as elementwise ops."""
    return jnp.stack([S[..., 0, 0] * x[..., 0] + S[..., 0, 1] * x[..., 1],
                      S[..., 1, 0] * x[..., 0] + S[..., 1, 1] * x[..., 1]], -1)


def stencil_mv(S: Stencil, X):
    """The stencil applied to the vertex displacements X (T, R, C, 2)."""
    R, C = X.shape[1:3]
    Xp = jnp.pad(X, ((0, 0), (1, 1), (1, 1), (0, 0)))
    out = 0.0
    for j, (dr, dc) in enumerate(_OFFSETS):
        out = out + _mv2(S.coef[j], Xp[:, 1 + dr:1 + dr + R, 1 + dc:1 + dc + C])
    return out


def normal_mv(y, block: Block, cfg: Config, rel, sten: Stencil | None = None):
    """J^T J (X, theta) for the energy of `jaxwarp.energy.residuals`, fused.

    `rel` is the block's `FaceGeometry` (`face_rel(block)`) and `sten` its `Stencil`
    (`stencil(block, cfg, rel)`), both computed once per solve; without `sten` it is built here.
    """
    X, theta = y
    dt = X.dtype
    if sten is None:
        sten = stencil(block, cfg, rel)
    # smoothness, bending, boundary, lines and the face diagonal
    out = stencil_mv(sten, X)
    # temporal chain, with frame 0 tied to the fixed previous mesh (homogeneous part)
    tl = block.tlink[:, None, None, None]
    d = tl * (X - jnp.concatenate([jnp.zeros_like(X[:1]), X[:-1]], axis=0))
    out = out + d - jnp.concatenate([d[1:], jnp.zeros_like(d[:1])], axis=0)
    if block.alink is not None:  # the second-difference term (ours), frames -2 and -1 held
        out = out + accel_mv(X, block.alink)
    # faces: [[diag(fw), -B], [-B^T, gram]] with B theta = sum_k fw_k A_i theta_k
    out = out - _face_force(theta, rel)
    out_th = _small_mv(rel.gram, theta) - _face_moment(X, rel)
    out_th = out_th.at[..., 0].add(block.fscale * theta[..., 0])
    out_th = out_th + block.fempty[..., None] * theta
    coh = jnp.asarray(_COH, dt)
    dc = block.coh[..., None] * coh * (
        theta - jnp.concatenate([jnp.zeros_like(theta[:1]), theta[:-1]], axis=0))
    out_th = out_th + dc - jnp.concatenate([dc[1:], jnp.zeros_like(dc[:1])], axis=0)
    return out, out_th


def _shift(a, k: int):
    """a[t - k] along axis 0 (k > 0: later; k < 0: earlier), zero where out of range."""
    T = a.shape[0]
    pad = [(0, 0)] * a.ndim
    if k > 0:
        pad[0] = (k, 0)
        return jnp.pad(a, pad)[:T]
    pad[0] = (0, -k)
    return jnp.pad(a, pad)[-k:]


def accel_mv(X, alink):
    """D2^T diag(alink) D2 X: the second-difference term's part of J^T J on the block's frames,
    with the frames before the block held (0 here), (T, R, C, 2)."""
    d = alink[:, None, None, None] * (X - 2.0 * _shift(X, 1) + _shift(X, 2))
    return d - 2.0 * _shift(d, -1) + _shift(d, -2)


def accel_bands(alink, after_alink=None):
    """The second-difference term's part of the vertex block as a pentadiagonal matrix in time:
    (diagonal, coupling t to t-1, coupling t to t-2), each (T,), the held frames' triples
    included (`after_alink` (2, T), `HeldAfter.alink`, or None)."""
    a1, a2 = _shift(alink, -1), _shift(alink, -2)  # alink[t + 1], alink[t + 2]
    diag = alink + 4.0 * a1 + a2
    e = -2.0 * (alink + a1)
    if after_alink is not None:
        h0, h1 = after_alink[0], after_alink[1]
        diag = diag + 4.0 * h0 + _shift(h0, -1) + h1
        e = e - 2.0 * h0
    e = e.at[0].set(0.0)
    f = alink.at[:2].set(0.0) if alink.shape[0] >= 2 else jnp.zeros_like(alink)
    return diag, e, f


# The multigrid holds the second-difference term approximately, as this many times lambda_a
# added to the links of its first-difference chain (its time lines are tridiagonal). 4 bounds
# the term from above ((2 - 2 cos w)^2 <= 4 (2 - 2 cos w)); full mode on training scene 2
# (640x480, 16 frames, default preset) took 66, 66, 68, 66 CG iterations at lambda_a 0, 32, 128,
# 512 with it, 66, 67, 74, 83 with 2 and 66, 74, 117, 197 without (0); H0 (exact) 352-358.
MG_ACCEL_CHAIN = 4.0


def accel_chain(alink, after_alink=None, c: float | None = None):
    """The links c (alink[t] + alink[t + 1]) / 2 on t-1 -> t that stand in for the second
    differences in a tridiagonal chain, and those to the frame held after, ((T,), (T,));
    c None: `MG_ACCEL_CHAIN`."""
    c = MG_ACCEL_CHAIN if c is None else c
    links = 0.5 * c * (alink + _shift(alink, -1))
    after = jnp.zeros_like(alink)
    if after_alink is not None:
        after = 0.5 * c * (after_alink[0] + after_alink[1])
    return links, after


class Preconditioner(eqx.Module):
    """M^{-1} from a block LDL^T factorisation of J^T J = [[A, -B], [-B^T, H_theta]].

    The similarities are eliminated exactly per face and frame (their 4 x 4 blocks; coherence
    enters only on the diagonal), and the vertex Schur complement A - B H_theta^{-1} B^T is
    approximated by A itself (smoothness, bending, boundary, lines, the face diagonal and the
    temporal chain), applied approximately by `vertex_solve`: one multigrid V-cycle, or the exact
    inverse of H0 (A without lines and faces). Applying it:
    y_theta = H_theta^{-1} r_theta; z_X = V(r_X + B y_theta); z_theta = H_theta^{-1}(r_theta +
    B^T z_X). It is symmetric positive definite (on the free unknowns) when V is.
    """

    vertex_solve: eqx.Module
    theta_inv: Float[Array, "T F 4 4"]
    rel: FaceGeometry
    check_solve: eqx.Module | None = None  # H0^{-1}, for `estimate` (None: the vertex solve)

    def theta_solve(self, rth):
        return _small_mv(self.theta_inv, rth)

    def _apply(self, y, vertex):
        rX, rth = y
        y_th = self.theta_solve(rth)
        zX = vertex(rX + _face_force(y_th, self.rel))
        zth = self.theta_solve(rth + _face_moment(zX, self.rel))
        return zX, zth

    def __call__(self, y):
        return self._apply(y, self.vertex_solve)

    def estimate(self, y):
        """The error of a residual y, estimated with H0 in place of the vertex block: H0 is below
        the vertex Schur complement (the lines and the face term only add to it), so in the
        energy norm this overestimates the error (r^T M0^{-1} r >= r^T H^{-1} r), where a cycle
        close to H^{-1} can underestimate it badly on the modes it does not hold."""
        return self._apply(y, self.vertex_solve if self.check_solve is None else self.check_solve)


def theta_blocks(block: Block, rel: FaceGeometry):
    """The 4x4 diagonal blocks of J^T J for the similarities, (T, F, 4, 4)."""
    w = block.fw
    M = rel.gram
    coh = jnp.asarray(_COH, w.dtype)
    c_next = jnp.concatenate([block.coh[1:], jnp.zeros_like(block.coh[:1])], axis=0)
    diag = (block.coh + c_next)[..., None] * coh + block.fempty[..., None]
    diag = diag.at[..., 0].add(block.fscale)
    return M + jax.vmap(jax.vmap(jnp.diag))(diag)


def make_preconditioner(block: Block, cfg: Config, rel, sten: Stencil | None = None,
                        kind: str | None = None, after_tlink=None, after_coh=None,
                        after_alink=None) -> Preconditioner:
    """The preconditioner of a block's J^T J: `kind` "mg" (the multigrid V-cycle on the vertex
    block, lines and faces included) or "h0" (the exact inverse of its line- and face-free part);
    None takes `cfg.preconditioner`. `sten` is the block's `Stencil` (built here when None).
    `after_tlink` (T,) and `after_coh` (T, F) are the links to a frame held fixed after the block
    (`HeldAfter`): they add lambda_t to the vertices' and lambda_c (2, 2, 1, 1) to the
    similarities' diagonal, and are held exactly (None: no such links).

    The second-difference term (`block.alink`, `after_alink` (2, T); ours) is held exactly by H0
    (a pentadiagonal solve in time per spatial mode), so H0 stays below the vertex block and the
    multigrid's error check (`Preconditioner.estimate`) stays an overestimate. The multigrid's
    time lines are tridiagonal: it holds the term as `MG_ACCEL_CHAIN` lambda_a more on its chain
    (`accel_chain`), which is not exact, only a preconditioner."""
    dt = block.fw.dtype
    mask = free_mask(cfg, dt)
    if kind is None:
        kind = getattr(cfg, "preconditioner", "h0")
    if after_tlink is None:
        after_tlink = jnp.zeros_like(block.tlink)
    bands = None if block.alink is None else accel_bands(block.alink, after_alink)
    if kind == "mg":
        if sten is None:
            sten = stencil(block, cfg, rel)
        eye = jnp.eye(2, dtype=dt)
        tlink_mg, after_mg = block.tlink, after_tlink
        if block.alink is not None:
            links, held = accel_chain(block.alink, after_alink)
            tlink_mg, after_mg = block.tlink + links, after_tlink + held
        coef = sten.coef.at[0].add(after_mg[:, None, None, None, None] * eye)
        vertex = make_multigrid(coef, tlink_mg, exact_border(cfg))
        check = make_h0_solve(cfg, block.tlink, mask, after_tlink, bands)
    elif kind == "h0":
        vertex = make_h0_solve(cfg, block.tlink, mask, after_tlink, bands)
        check = None
    else:
        raise ValueError(f"preconditioner must be 'mg' or 'h0', got {kind!r}")
    theta = theta_blocks(block, rel)
    if after_coh is not None:
        theta = theta + jax.vmap(jax.vmap(jnp.diag))(after_coh[..., None] * jnp.asarray(_COH, dt))
    return Preconditioner(vertex_solve=vertex, theta_inv=jnp.linalg.inv(theta), rel=rel,
                          check_solve=check)
