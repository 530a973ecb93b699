"""solve_block with the second-difference term (`Config.accel`) against a float64 direct sparse
solve of the same energy (`assemble`, which has the term's rows), with the two frames held
before the block, for both preconditioners: the CG still converges to its tolerance."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, residuals, stack_block
from jaxwarp.energy._data import MAX_ROWS_PER_QUAD
from jaxwarp.solve import SlotAssigner, identity_start, solve_block
from jaxwarp.testing import assemble, direct_solve, free_columns, unflatten

H, W, FOCAL, T, F = 120, 160, 70.0, 3, 2
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0], [60.0, 20.0, 60.0, 80.0]])
BASE = make_config("default", height=H, width=W, rows=7, cols=9, normalise=False, accel=512.0)


@functools.lru_cache(maxsize=None)
def _blocks(kind):
    cfg = BASE.replace(preconditioner=kind)
    fds = [frame_data(cfg, FOCAL, [(0, 12.0 + 3 * t, 14.0, 42.0 + 3 * t, 50.0)], None, LINES)
           for t in range(T)]
    a = SlotAssigner()
    slots = [a.assign(fd.face_ids.tolist()) for fd in fds]
    r, c = np.meshgrid(np.arange(7), np.arange(9), indexing="ij")
    wave = np.stack([np.sin(r + c), np.cos(r - c)], axis=-1)
    kw = dict(prev_x=1.5 * wave, prev2_x=0.5 * wave, prev_theta=np.tile([1.0, 0, 0, 0], (F, 1)),
              prev_tracks={0: 0})
    b32 = stack_block(cfg, fds, slots, T, F, MAX_ROWS_PER_QUAD, **kw)
    with jax.enable_x64(True):
        b64 = stack_block(cfg, fds, slots, T, F, MAX_ROWS_PER_QUAD, dtype=jnp.float64, **kw)
    return cfg, b32, b64


def test_assembled_energy_is_the_residuals_energy():
    cfg, _, b64 = _blocks("h0")
    assert np.all(np.asarray(b64.alink) > 0)  # every triple on, frames -2 and -1 included
    A, b = assemble(b64, cfg)
    rng = np.random.default_rng(3)
    y = np.concatenate([rng.normal(size=T * 7 * 9 * 2),
                        rng.normal([1, 0, 0, 0], 0.1, size=(T * F, 4)).ravel()])
    X, theta = unflatten(y, b64)
    with jax.enable_x64(True):
        got = float(sum(jnp.sum(r**2) for r in residuals((jnp.asarray(X), jnp.asarray(theta)),
                                                          b64, cfg)))
    np.testing.assert_allclose(got, float(np.sum((A @ y - b) ** 2)), rtol=1e-10)


@pytest.mark.parametrize("kind", ["h0", "mg"])
def test_matches_direct_solve(kind):
    cfg, b32, b64 = _blocks(kind)
    A, b = assemble(b64, cfg)
    X_ref, _ = unflatten(direct_solve(A, b, free_columns(b64, cfg)), b64)
    sol = solve_block(b32, identity_start(b32), cfg)
    assert bool(sol.ok) and float(sol.error_px) <= 2 * cfg.tol_px
    assert np.abs(np.asarray(sol.X, np.float64) - X_ref).max() <= 0.01  # px
