"""One solve of one block of frames: optimistix Gauss-Newton with the `NormalPCG` lineax solver.

The energy is linear least squares, so Gauss-Newton reaches the optimum in its first step; the
second step finds nothing left to do and terminates it. Every mode (full, window, sequential,
per-frame) calls `solve_block` through one driver (`BlockDriver`); they differ only in the blocks
they schedule.

A block's frames can be tied to fixed frames on either side: the frame before through the
`Block` itself (`prev_x`, `prev_theta`, `tlink[0]`, `coh[0]`), the frame after through a
`HeldAfter`: the same temporal and coherence terms (Eq. temporal_term, Eq.
coherence_embedding_term) on the link from the block's last frame to a mesh held fixed after it.
The second-difference term (`Config.accel`, ours) reaches two frames each way: `prev2_x` in the
`Block`, and the two frames held after it in the `HeldAfter` (`x`, `x2`).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from equinox.internal import ω
from jaxtyping import Array, Bool, Float, Int, PyTree, Scalar

from .._config import Config
from ..energy import Block, accel_weight, residuals
from ._cache import Exported, variants
from ._normal import FaceGeometry, Preconditioner, Stencil, face_rel, face_window
from ._normal import free_mask, make_preconditioner, normal_mv, stencil
from ._pcg import NormalPCG, pcg

__all__ = ["BlockSolution", "HeldAfter", "held_after", "solve_block", "identity_start", "host_start",
           "compile_count", "compile_solve_block", "lower_solve_block", "held_after_residuals", "block_gradient",
           "solve_linear"]

Solution = tuple[Float[Array, "T R C 2"], Float[Array, "T F 4"]]


class BlockSolution(eqx.Module):
    """The solve of one block.

    Attributes:
        X: (T, R, C, 2) vertex displacements from the grid.
        theta: (T, F, 4) the slots' similarities (a, b, t_x, t_y) about the face centres.
        error_px: the estimated largest vertex error left, px (the preconditioned gradient).
        ok: whether the solve met its tolerance (and everything is finite).
        iterations: the CG steps of all Gauss-Newton steps together.
        steps: the Gauss-Newton steps.
    """

    X: Float[Array, "T R C 2"]
    theta: Float[Array, "T F 4"]
    error_px: Float[Array, ""]
    ok: Bool[Array, ""]
    iterations: Int[Array, ""]
    steps: Int[Array, ""]


class HeldAfter(eqx.Module):
    """The link of a block's frames to a frame held fixed after the block.

    Attributes:
        tlink: (T,) lambda_t on the link from frame t to the held mesh (nonzero at the block's
            last real frame only; all zero: no frame held after).
        x: (R, C, 2) the held frame's displacement.
        coh: (T, F) lambda_c where slot k of frame t holds the held frame's track in that slot.
        theta: (F, 4) the held frame's similarities, by slot.
        alink: (2, T) lambda_a on the second differences that cross the block's end (ours,
            `Config.accel`): row 0 on the triple t-1, t, h1 and row 1 on t, h1, h2, with h1 = `x`
            and h2 = `x2` the two frames held after the block (nonzero at its last real frame
            only; frame t-1 = -1 is the block's `prev_x`). None when the block has no such term.
        x2: (R, C, 2) the frame two after the block (None with `alink`).
    """

    tlink: Float[Array, " T"]
    x: Float[Array, "R C 2"]
    coh: Float[Array, "T F"]
    theta: Float[Array, "F 4"]
    alink: Float[Array, "2 T"] | None = None
    x2: Float[Array, "R C 2"] | None = None


_COH_SCALE = np.array([math.sqrt(2.0), math.sqrt(2.0), 1.0, 1.0])  # ||S||_F^2 = 2(a^2 + b^2)


def held_after(block: Block, cfg: Config, n: int | None = None, x=None, theta=None,
               tracks: dict | None = None, slots: dict | None = None, *, x2=None,
               before: bool = False) -> HeldAfter:
    """The `HeldAfter` of a block whose real frames are 0 .. n - 1 (n frames, the rest padding).

    `x` (R, C, 2) and `theta` (F', 4) are the held frame's displacement and similarities by slot,
    `tracks` its track -> slot map and `slots` the block's last frame's. None for `x`: no frame
    is held after the block (all links zero). `x2` is the frame held two after the block (None:
    none), and `before` whether the block holds a frame before it (`prev_x`): only the
    second-difference term reads them (the triple n-2, n-1, n of a one-frame block needs it).
    """
    T, F = block.fw.shape[:2]
    R, C = block.grid.shape[:2]
    dt = block.fw.dtype
    tl = np.zeros(T)
    coh = np.zeros((T, F))
    hx = np.zeros((R, C, 2))
    th = np.tile([1.0, 0.0, 0.0, 0.0], (F, 1))
    if x is not None and n:
        tl[n - 1] = cfg.temporal
        hx = np.asarray(x, np.float64)
        if theta is not None:
            theta = np.asarray(theta, np.float64)
            k = min(F, theta.shape[0])
            th[:k] = theta[:k]
        present = np.asarray(block.fempty)[n - 1] == 0
        for tid, s in (slots or {}).items():
            if s < F and present[s] and (tracks or {}).get(tid) == s:
                coh[n - 1, s] = cfg.coherence
    put = lambda a: jax.device_put(np.asarray(a, dt))  # noqa: E731 (on the host: no compile)
    if block.alink is None:
        return HeldAfter(tlink=put(tl), x=put(hx), coh=put(coh), theta=put(th))
    al = np.zeros((2, T))
    hx2 = np.zeros((R, C, 2))
    if x is not None and n:
        w_acc = accel_weight(cfg)
        if n >= 2 or before:
            al[0, n - 1] = w_acc
        if x2 is not None:
            al[1, n - 1] = w_acc
            hx2 = np.asarray(x2, np.float64)
    return HeldAfter(tlink=put(tl), x=put(hx), coh=put(coh), theta=put(th), alink=put(al),
                     x2=put(hx2))


def held_after_residuals(y: Solution, after: HeldAfter, block: Block | None = None):
    """Eq. temporal_term and Eq. coherence_embedding_term on the links to the frame held after
    the block: sqrt(lambda_t) (v^(n+1) - v^(n)) and sqrt(lambda_c) (S, t)^(n+1) - (S, t)^(n),
    ((T, R, C, 2), (T, F, 4)); zero where `after` has no link. With the second-difference term
    (`after.alink`, ours; `block` gives `prev_x`) also sqrt(lambda_a) (h1 - 2 v^(t) + v^(t-1))
    and sqrt(lambda_a) (h2 - 2 h1 + v^(t)) (two more (T, R, C, 2))."""
    X, theta = y
    rx = jnp.sqrt(after.tlink)[:, None, None, None] * (after.x - X)
    scale = jnp.asarray(_COH_SCALE, theta.dtype)
    rth = jnp.sqrt(after.coh)[..., None] * (after.theta - theta) * scale
    if after.alink is None:
        return rx, rth
    prev = jnp.concatenate([block.prev_x[None], X[:-1]], axis=0)
    a = jnp.sqrt(after.alink)[:, :, None, None, None]
    ra0 = a[0] * (after.x - 2.0 * X + prev)
    ra1 = a[1] * (after.x2 - 2.0 * after.x + X)
    return rx, rth, ra0, ra1


def identity_start(block: Block) -> Solution:
    """The identity mesh and identity similarities: the starting point of a cold solve."""
    T, F = block.fw.shape[:2]
    X = jnp.zeros_like(block.dstereo)
    theta = jnp.broadcast_to(jnp.array([1.0, 0.0, 0.0, 0.0], X.dtype), (T, F, 4))
    return X, theta


def host_start(block: Block, warm=None) -> tuple[np.ndarray, np.ndarray]:
    """`identity_start` made on the host, as numpy arrays (no device op to compile), with
    frame j set to `warm[j]` = (X (R, C, 2), theta (F', 4)) where it is given."""
    T, F = block.fw.shape[:2]
    dt = np.dtype(block.dstereo.dtype)
    X = np.zeros(block.dstereo.shape, dt)
    theta = np.tile(np.array([1.0, 0.0, 0.0, 0.0], dt), (T, F, 1))
    for j, w in enumerate((warm or [])[:T]):
        if w is not None:
            X[j] = w[0]
            k = min(F, np.shape(w[1])[0])
            theta[j, :k] = np.asarray(w[1])[:k]
    return X, theta


class _Data(eqx.Module):
    """What the operator, the preconditioner and the residuals of one solve read."""

    block: Block
    after: HeldAfter
    rel: FaceGeometry
    sten: Stencil
    precond: Preconditioner


def _make_data(block: Block, cfg: Config, window=None, after: HeldAfter | None = None) -> _Data:
    rel = face_rel(block, window)
    if after is None:
        after = held_after(block, cfg)
    sten = stencil(block, cfg, rel)
    return _Data(block, after, rel, sten,
                 make_preconditioner(block, cfg, rel, sten, after_tlink=after.tlink,
                                     after_coh=after.coh, after_alink=after.alink))


def _fn(y: Solution, args: tuple[Block, HeldAfter], cfg: Config):
    """The residuals of Eq. total_cost_video over the block, with the links held after it."""
    block, after = args
    return (*residuals(y, block, cfg), *held_after_residuals(y, after, block))


def _mv(y: Solution, data: _Data, cfg: Config):
    """J^T J y: the fused stencil (`normal_mv`) plus the diagonal of the held-after links."""
    X, theta = y
    out, out_th = normal_mv(y, data.block, cfg, data.rel, data.sten)
    a = data.after
    out = out + a.tlink[:, None, None, None] * X
    out_th = out_th + a.coh[..., None] * jnp.asarray(_COH_SCALE**2, theta.dtype) * theta
    if a.alink is not None:  # the second differences across the block's end (ours)
        a0, a1 = (a.alink[i][:, None, None, None] for i in range(2))
        prev = jnp.concatenate([jnp.zeros_like(X[:1]), X[:-1]], axis=0)
        d = a0 * (prev - 2.0 * X)  # the triple t-1, t, h1 (h1 held: 0 here)
        out = out - 2.0 * d + jnp.concatenate([d[1:], jnp.zeros_like(d[:1])], axis=0)
        out = out + a1 * X  # the triple t, h1, h2
    return out, out_th


def _pc(y: Solution, data: _Data):
    return data.precond(y)


def _est(y: Solution, data: _Data):
    return data.precond.estimate(y)


class _NewtonState(eqx.Module):
    newton: PyTree[Array]
    result: optx.RESULTS
    iterations: Int[Array, ""]


class _CountingNewton(optx.AbstractDescent):
    """`optx.NewtonDescent`'s step (a linear solve of J delta = r), keeping count of the linear
    solver's steps over the whole solve, so that the result reports them."""

    linear_solver: lx.AbstractLinearSolver

    def init(self, y, f_info_struct) -> _NewtonState:
        del f_info_struct
        return _NewtonState(y, optx.RESULTS.successful, jnp.array(0))

    def query(self, y, f_info, state: _NewtonState) -> _NewtonState:
        del y
        out = lx.linear_solve(f_info.jac, f_info.residual, self.linear_solver, throw=False)
        return _NewtonState(out.value, optx.RESULTS.promote(out.result),
                            state.iterations + out.stats["num_steps"])

    def step(self, step_size: Scalar, state: _NewtonState):
        return (-step_size * state.newton**ω).ω, state.result


class _GaussNewton(optx.AbstractGaussNewton):
    """`optx.GaussNewton` with the counting Newton descent."""

    rtol: float
    atol: float
    norm: Any
    descent: _CountingNewton
    search: optx.LearningRate
    verbose: Any

    def __init__(self, rtol: float, atol: float, linear_solver: lx.AbstractLinearSolver):
        self.rtol, self.atol, self.norm = rtol, atol, optx.max_norm
        self.descent = _CountingNewton(linear_solver)
        self.search = optx.LearningRate(1.0)
        self.verbose = lambda **kw: None


def compile_count() -> int:
    """How many variants of the solve this process has made ready (a recompile counter: each
    is one trace and XLA compile, or one load of the exported solve and its executable from
    the caches on disk, `jaxwarp.solve._cache`)."""
    return variants()


def solve_block(block: Block, y0: Solution, cfg: Config, *, after: HeldAfter | None = None,
                window: tuple[int, int] | None = None) -> BlockSolution:
    """Minimise Eq. total_cost_video over one block, starting from y0 = (X, theta).

    `after` holds a frame fixed after the block (`held_after`; None: none). Compiled once per
    block shape, config and face window (`face_window`: a few sizes). `window` None takes the
    block's own; a driver that solves many blocks passes the largest it has used, so that a face
    coming closer costs a compile or two, not one per size. The window is read from the block on
    the host: call it with concrete arrays, not under jit.
    """
    if window is None:
        window = face_window(block)
    if after is None:
        after = held_after(block, cfg)
    return _SOLVE(block, y0, after, cfg=cfg, window=tuple(window))


def compile_solve_block(block: Block, y0: Solution, cfg: Config, *,
                        after: HeldAfter | None = None,
                        window: tuple[int, int] | None = None) -> None:
    """Make `solve_block`'s variant for these arguments ready without solving: compiled, or
    loaded from the caches on disk."""
    if window is None:
        window = face_window(block)
    if after is None:
        after = held_after(block, cfg)
    _SOLVE.prepare(block, y0, after, cfg=cfg, window=tuple(window))


def lower_solve_block(block: Block, y0: Solution, cfg: Config, *,
                      after: HeldAfter | None = None, window: tuple[int, int] | None = None):
    """`jax.jit(...).lower` of the solve of this block: `.compile()` it to time the compile (or
    to compile ahead of time); the compiled function takes (block, y0, after)."""
    if window is None:
        window = face_window(block)
    if after is None:
        after = held_after(block, cfg)
    return _solve.lower(block, y0, after, cfg=cfg, window=tuple(window))


@functools.partial(jax.jit, static_argnames=("cfg", "window"))
def _solve(block: Block, y0: Solution, after: HeldAfter, cfg: Config, window) -> BlockSolution:
    data = _make_data(block, cfg, window, after)
    y0 = (y0[0] * free_mask(cfg, y0[0].dtype), y0[1])  # the exact border: start on the border
    lin = NormalPCG(matvec=functools.partial(_mv, cfg=cfg), precond=_pc, data=data,
                    tol=cfg.tol_px, max_steps=cfg.max_iters, estimate=_est)
    solver = _GaussNewton(rtol=0.0, atol=cfg.tol_px, linear_solver=lin)
    fn = functools.partial(_fn, cfg=cfg)
    args = (block, after)
    sol = optx.least_squares(fn, solver, y0, args, max_steps=6, throw=False)
    X, theta = sol.value
    # An independent check of the answer: the preconditioned gradient estimates the error left.
    _, vjp = jax.vjp(lambda y: fn(y, args), sol.value)
    grad = vjp(fn(sol.value, args))[0]
    err = jnp.max(jnp.abs(data.precond.estimate(grad)[0]))
    finite = jnp.all(jnp.isfinite(X)) & jnp.all(jnp.isfinite(theta)) & jnp.isfinite(err)
    ok = finite & (err <= 2.0 * cfg.tol_px) & (sol.result == optx.RESULTS.successful)
    X0, th0 = identity_start(block)
    X = jnp.where(finite, X, X0)
    theta = jnp.where(finite, theta, th0)
    err = jnp.where(finite, err, jnp.inf)
    return BlockSolution(X, theta, err, ok, sol.state.descent_state.iterations,
                         sol.stats["num_steps"])


def block_gradient(block: Block, y: Solution, cfg: Config, *, after: HeldAfter | None = None
                   ) -> Solution:
    """The gradient J^T r of the block's energy (`_fn`: with the frames held before and after
    it) at y. With both neighbours held it is the whole video's energy gradient with respect to
    the block's unknowns (the energy only links neighbouring frames)."""
    if after is None:
        after = held_after(block, cfg)
    return _GRADIENT(block, y, after, cfg=cfg)


@functools.partial(jax.jit, static_argnames=("cfg",))
def _gradient(block: Block, y: Solution, after: HeldAfter, cfg: Config) -> Solution:
    fn = functools.partial(_fn, cfg=cfg)
    args = (block, after)
    r, vjp = jax.vjp(lambda v: fn(v, args), y)
    return vjp(r)[0]


def solve_linear(block: Block, rhs: Solution, cfg: Config, *, window=None):
    """x with J^T J x = rhs for the block's operator (its frames' links to held neighbours
    included, their values not), by the same PCG: ((T, R, C, 2), (T, F, 4), CG steps)."""
    if window is None:
        window = face_window(block)
    return _LINEAR(block, rhs, held_after(block, cfg), cfg=cfg, window=tuple(window))


@functools.partial(jax.jit, static_argnames=("cfg", "window"))
def _linear(block: Block, rhs: Solution, after: HeldAfter, cfg: Config, window):
    data = _make_data(block, cfg, window, after)
    zero = jax.tree.map(jnp.zeros_like, rhs)
    x, steps, _ = pcg(lambda y: _mv(y, data, cfg), lambda y: _pc(y, data), rhs, zero,
                      tol=cfg.tol_px, max_steps=cfg.max_iters, estimate=lambda y: _est(y, data))
    return x[0], x[1], steps



# Each variant is traced once and kept on disk as exported StableHLO (`_cache.Exported`): a new
# run of a cached shape skips the seconds of tracing.
_SOLVE = Exported("solve", _solve, lambda leaves: BlockSolution(*leaves))
_GRADIENT = Exported("gradient", _gradient, tuple)
_LINEAR = Exported("linear", _linear, tuple)
