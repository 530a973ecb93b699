"""solve_block against a float64 direct sparse solve of the same energy (`assemble` + spsolve), with
the soft border of the paper and with the exact border (the fixed unknowns eliminated)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, residuals, stack_block
from jaxwarp.energy._data import MAX_ROWS_PER_QUAD
from jaxwarp.testing import assemble, direct_solve, free_columns, unflatten
from jaxwarp.solve import SlotAssigner, identity_start, solve_block

# 160 x 120 px at about 110 degrees diagonal FOV; 2 frames, 2 faces moving a little, a mask,
# 3 lines. The block sizes (T 2, F 2, K = 8 line rows per quad) are those solve_meshes picks for
# such a clip; they are shared with the API tests. (Quads with several line rows are covered by
# tests/test_solve_normal_operator.py: the solver sees lines only through normal_mv.)
H, W, FOCAL = 120, 160, 70.0
T, F = 2, 2
CONFIGS = {
    "paper": make_config("paper", height=H, width=W),  # its own 25 x 33 mesh, soft border
    # per-vertex weights (normalised, a 20 px cell of this 7 x 9 mesh weighs 64 units of area)
    "default": make_config("default", height=H, width=W, rows=7, cols=9, normalise=False),
    "default-soft": make_config("default", height=H, width=W, rows=7, cols=9, normalise=False,
                                border="soft"),
    "default-13x17": make_config("default", height=H, width=W, rows=13, cols=17),
    # the multigrid preconditioner: three levels (13 x 17, 7 x 9, 4 x 5), so the V-cycle is
    # exercised
    "default-13x17-mg": make_config("default", height=H, width=W, rows=13, cols=17,
                                    preconditioner="mg"),
}
PRESETS = sorted(CONFIGS)
BOXES = [
    [(0, 12.0, 14.0, 42.0, 50.0), (1, 112.0, 60.0, 140.0, 92.0)],
    [(0, 15.0, 14.0, 45.0, 50.0), (1, 110.0, 61.0, 138.0, 93.0)],
]
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0], [60.0, 20.0, 60.0, 80.0]])


def _mask():
    mask = np.ones((H, W), bool)
    mask[100:] = False  # the subject mask cuts the lower face's region
    return mask


@functools.lru_cache(maxsize=None)
def _blocks(preset):
    """The float32 block the solver sees and the same data stacked in float64."""
    cfg = CONFIGS[preset]
    fds = [frame_data(cfg, FOCAL + 2 * t, BOXES[t], _mask(), LINES) for t in range(T)]
    assert all(fd.num_faces == 2 for fd in fds) and all(fd.num_pieces > 0 for fd in fds)
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in fds]
    K = MAX_ROWS_PER_QUAD  # what the driver packs (its one K), so the variants are shared
    b32 = stack_block(cfg, fds, slots, T, F, K)
    with jax.enable_x64(True):
        b64 = stack_block(cfg, fds, slots, T, F, K, dtype=jnp.float64)
    return cfg, b32, b64


@functools.lru_cache(maxsize=None)
def _reference(preset):
    cfg, _, b64 = _blocks(preset)
    A, b = assemble(b64, cfg)
    return unflatten(direct_solve(A, b, free_columns(b64, cfg)), b64)


@pytest.mark.parametrize("preset", PRESETS)
def test_assembled_energy_is_the_residuals_energy(preset):
    # the reference is only a reference if it is the same energy: ||A y - b||^2 = sum r(y)^2
    cfg, _, b64 = _blocks(preset)
    A, b = assemble(b64, cfg)
    rng = np.random.default_rng(9)
    R, C = cfg.rows, cfg.cols
    y = np.concatenate([rng.normal(size=T * R * C * 2),
                        rng.normal([1, 0, 0, 0], 0.1, size=(T * F, 4)).ravel()])
    want = float(np.sum((A @ y - b) ** 2))
    X, theta = unflatten(y, b64)
    with jax.enable_x64(True):
        energy = jax.jit(lambda y, b: sum(jnp.sum(r**2) for r in residuals(y, b, cfg)))
        got = float(energy((jnp.asarray(X), jnp.asarray(theta)), b64))
    np.testing.assert_allclose(got, want, rtol=1e-10)


@pytest.mark.parametrize("preset", PRESETS)
def test_matches_direct_solve(preset):
    cfg, b32, _ = _blocks(preset)
    X_ref, theta_ref = _reference(preset)
    assert np.abs(X_ref).max() > 1.0  # the faces really move the mesh
    sol = solve_block(b32, identity_start(b32), cfg)
    assert bool(sol.ok) and float(sol.error_px) <= 2 * cfg.tol_px
    X = np.asarray(sol.X, np.float64)
    assert np.abs(X - X_ref).max() <= 0.01  # px
    # the face translations (px, about the face centres) agree as well
    theta = np.asarray(sol.theta, np.float64)
    assert np.abs(theta[..., 2:] - theta_ref[..., 2:]).max() <= 0.01
    assert np.abs(theta[..., :2] - theta_ref[..., :2]).max() <= 1e-3
