"""One solve of one block of frames: optimistix Gauss-Newton with the `NormalPCG` lineax solver.

The energy is linear least squares, so Gauss-Newton reaches the optimum in its first step; the
second step finds nothing left to do and terminates it. Every mode (full, window, sequential,
per-frame) calls `solve_block`; they differ only in the block they build.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._config import Config
from ..energy import Block, residuals
from ._normal import face_rel, face_window, free_mask, make_preconditioner, normal_mv, stencil
from ._pcg import NormalPCG

__all__ = ["BlockSolution", "solve_block", "identity_start", "compile_count", "lower_solve_block"]


class BlockSolution(eqx.Module):
    """X (T, R, C, 2) displacements, theta (T, F, 4) similarities (about the face centres),
    `error_px` the estimated largest vertex error, `ok` whether the solve met its tolerance."""

    X: jax.Array
    theta: jax.Array
    error_px: jax.Array
    ok: jax.Array


def identity_start(block: Block):
    """The identity mesh and identity similarities: the starting point of a cold solve."""
    T, F = block.fw.shape[:2]
    X = jnp.zeros_like(block.dstereo)
    theta = jnp.broadcast_to(jnp.array([1.0, 0.0, 0.0, 0.0], X.dtype), (T, F, 4))
    return X, theta


class _Data(eqx.Module):
    block: Block
    rel: eqx.Module
    sten: eqx.Module
    precond: eqx.Module


def _make_data(block: Block, cfg: Config, window=None) -> _Data:
    rel = face_rel(block, window)
    sten = stencil(block, cfg, rel)
    return _Data(block, rel, sten, make_preconditioner(block, cfg, rel, sten))


_WINDOWS: dict = {}  # the largest face window used per block shape and config: it only grows


def _window(block: Block, cfg: Config) -> tuple[int, int]:
    key = (cfg, block.fw.shape, block.line_rows.shape)
    wr, wc = face_window(block)
    old = _WINDOWS.get(key, (0, 0))
    _WINDOWS[key] = win = (max(wr, old[0]), max(wc, old[1]))
    return win


def solve_block(block: Block, y0, cfg: Config) -> BlockSolution:
    """Minimise Eq. total_cost_video over one block, starting from y0 = (X, theta).

    Compiled once per block shape, config and face window (`face_window`: a few sizes, and per
    block shape it only grows, so a face that comes closer costs a compile or two, not one per
    size). The window is read from the block on the host: call it with concrete arrays, not
    under jit.
    """
    return _solve(block, y0, cfg, _window(block, cfg))


def lower_solve_block(block: Block, y0, cfg: Config):
    """`jax.jit(...).lower` of the solve of this block: `.compile()` it to time the compile."""
    return _solve.lower(block, y0, cfg=cfg, window=_window(block, cfg))


def compile_count() -> int:
    """How many variants of the solve have been compiled in this process (a recompile counter)."""
    return _solve._cache_size()


@functools.partial(jax.jit, static_argnames=("cfg", "window"))
def _solve(block: Block, y0, cfg: Config, window) -> BlockSolution:
    data = _make_data(block, cfg, window)
    y0 = (y0[0] * free_mask(cfg, y0[0].dtype), y0[1])  # the exact border: start on the border
    lin = NormalPCG(
        matvec=functools.partial(_mv, cfg=cfg), precond=_pc, data=data,
        tol=cfg.tol_px, max_steps=cfg.max_iters,
    )
    solver = optx.GaussNewton(rtol=0.0, atol=cfg.tol_px, linear_solver=lin)
    fn = lambda y, args: residuals(y, block, cfg)  # noqa: E731
    sol = optx.least_squares(fn, solver, y0, max_steps=6, throw=False)
    X, theta = sol.value
    # An independent check of the answer: the preconditioned gradient estimates the error left.
    _, vjp = jax.vjp(lambda y: residuals(y, block, cfg), sol.value)
    grad = vjp(residuals(sol.value, block, cfg))[0]
    err = jnp.max(jnp.abs(data.precond(grad)[0]))
    finite = jnp.all(jnp.isfinite(X)) & jnp.all(jnp.isfinite(theta)) & jnp.isfinite(err)
    ok = finite & (err <= 2.0 * cfg.tol_px) & (sol.result == optx.RESULTS.successful)
    X0, th0 = identity_start(block)
    X = jnp.where(finite, X, X0)
    theta = jnp.where(finite, theta, th0)
    err = jnp.where(finite, err, jnp.inf)
    return BlockSolution(X, theta, err, ok)


def _mv(y, data: _Data, cfg: Config):
    return normal_mv(y, data.block, cfg, data.rel, data.sten)


def _pc(y, data: _Data):
    return data.precond(y)
