"""A preconditioned CG on the normal equations, as a lineax solver.

optimistix's Gauss-Newton hands its linear solver the Jacobian J of the residuals and asks for the
least-squares step delta = argmin ||J delta - r||. `NormalPCG` answers it from the normal equations
J^T J delta = J^T r: J^T r comes from the operator itself (lineax transposes the linearised
residual function), J^T J from the fused stencil `normal_mv`, and the preconditioner from
`make_preconditioner`. Unlike `lineax.CG`, whose tolerance is per element relative to the right
hand side, it stops on what the user cares about: the preconditioned residual M^{-1}(b - Hx),
an estimate of the remaining vertex error in pixels, below `tol`.
"""

from __future__ import annotations

from typing import Any, Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx

__all__ = ["pcg", "NormalPCG"]


def _dot(a, b):
    return sum(jnp.vdot(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def _axpy(alpha, x, y):
    return jax.tree.map(lambda u, v: alpha * u + v, x, y)


def _err(z):
    """Estimated vertex error in px: the largest entry of the preconditioned residual's vertices."""
    return jnp.max(jnp.abs(z[0]))


def pcg(matvec: Callable, precond: Callable, b, x0, *, tol: float, max_steps: int,
        estimate: Callable | None = None):
    """Preconditioned conjugate gradients for SPD H x = b.

    Returns (x, steps, err) where err estimates max |x - x*| over the vertices from
    M^{-1}(b - H x). Stops when err <= tol or after max_steps.

    `estimate` (r -> E r), when given, is a second, safer error estimate: a preconditioner close
    to H^{-1} (a multigrid cycle) can say little about error modes it does not hold, so that
    M^{-1} r underestimates the error. Once M^{-1} r is below tol, err is max |E r| instead
    (computed only then), and the iteration goes on until that is below tol as well.
    """

    def error(r, z):
        cheap = _err(z)
        if estimate is None:
            return cheap
        return jax.lax.cond(cheap > tol, lambda: cheap,
                            lambda: jnp.maximum(cheap, _err(estimate(r))))

    r = jax.tree.map(lambda u, v: u - v, b, matvec(x0))
    z = precond(r)
    gamma = _dot(r, z)

    def cond(state):
        _, _, _, _, _, step, err = state
        return (step < max_steps) & (err > tol)

    def body(state):
        x, r, z, p, gamma, step, _ = state
        Hp = matvec(p)
        alpha = gamma / _dot(p, Hp)
        x = _axpy(alpha, p, x)
        r = _axpy(-alpha, Hp, r)
        z = precond(r)
        gamma_new = _dot(r, z)
        p = _axpy(gamma_new / gamma, p, z)
        return x, r, z, p, gamma_new, step + 1, error(r, z)

    state = (x0, r, z, z, gamma, jnp.array(0), error(r, z))
    x, _, _, _, _, steps, err = jax.lax.while_loop(cond, body, state)
    return x, steps, err


class NormalPCG(lx.AbstractLinearSolver):
    """Least-squares solve of J delta = r by PCG on J^T J delta = J^T r.

    Attributes:
        matvec: (y, data) -> J^T J y (the fused stencil).
        precond: (y, data) -> M^{-1} y.
        estimate: (y, data) -> E y, a second error estimate checked once M^{-1} r meets tol
            (`pcg`); None: M^{-1} r alone.
        data: the arrays both need (a pytree).
        tol: stop when the estimated vertex error is below this (px).
        max_steps: CG iteration cap; reaching it is reported as `max_steps_reached`.
    """

    matvec: Callable = eqx.field(static=True)
    precond: Callable = eqx.field(static=True)
    data: Any
    tol: float = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    estimate: Callable | None = eqx.field(static=True, default=None)

    def init(self, operator: lx.AbstractLinearOperator, options: dict[str, Any]):
        del options
        return operator

    def compute(self, state, vector, options):
        rhs = state.transpose().mv(vector)
        x0 = options.get("y0", jax.tree.map(jnp.zeros_like, rhs))
        mv = lambda y: self.matvec(y, self.data)  # noqa: E731
        pc = lambda y: self.precond(y, self.data)  # noqa: E731
        est = None if self.estimate is None else (lambda y: self.estimate(y, self.data))
        x, steps, err = pcg(mv, pc, rhs, x0, tol=self.tol, max_steps=self.max_steps,
                            estimate=est)
        result = lx.RESULTS.where(err <= self.tol, lx.RESULTS.successful,
                                  lx.RESULTS.max_steps_reached)
        return x, result, {"num_steps": steps, "error_estimate": err}

    def transpose(self, state, options):
        return state.transpose(), options

    def conj(self, state, options):
        return state, options

    def assume_full_rank(self):
        return True
