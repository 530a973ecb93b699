"""smoothness_residual: E_s on the displacement, sqrt(2 lambda_s) (X_j - X_i) per 4-neighbour
edge."""

import jax.numpy as jnp
import numpy as np

from jaxwarp import make_config
from jaxwarp.energy import smoothness_residual
from jaxwarp.projection import uniform_grid

# 2 x 2 vertices on a 16 x 12 frame; lambda_s = 2 so that sqrt(2 lambda_s) = 2.
CFG = make_config("paper", height=12, width=16, rows=2, cols=2, smooth=2.0)


def _one_vertex_moved():
    X = np.zeros((1, 2, 2, 2))
    X[0, 0, 0] = (1.0, 0.0)  # vertex (r=0, c=0) moved by (1, 0)
    return X


def test_shapes():
    horiz, vert = smoothness_residual(jnp.zeros((3, 2, 2, 2)), CFG)
    assert horiz.shape == (3, 2, 1, 2)  # (T, R, C-1, 2): edges (r, c)-(r, c+1)
    assert vert.shape == (3, 1, 2, 2)  # (T, R-1, C, 2): edges (r, c)-(r+1, c)


def test_one_vertex_displaced():
    horiz, vert = smoothness_residual(jnp.asarray(_one_vertex_moved(), jnp.float32), CFG)
    # horizontal edges: (0,0)-(0,1): 2 * (X01 - X00) = 2 * (0 - 1, 0) = (-2, 0); (1,0)-(1,1): 0
    np.testing.assert_array_equal(np.asarray(horiz)[0, :, 0], [[-2.0, 0.0], [0.0, 0.0]])
    # vertical edges: (0,0)-(1,0): 2 * (X10 - X00) = (-2, 0); (0,1)-(1,1): 0
    np.testing.assert_array_equal(np.asarray(vert)[0, 0], [[-2.0, 0.0], [0.0, 0.0]])


def test_energy_is_the_double_sum():
    # E_s = sum_i sum_{j in N(i)} ||(v_i - v_j) - (p_i - p_j)||^2: the moved vertex has 2
    # neighbours, each edge is counted from both ends: 4 terms of 1, times lambda_s = 2 -> 8
    horiz, vert = smoothness_residual(jnp.asarray(_one_vertex_moved(), jnp.float32), CFG)
    assert float(jnp.sum(horiz**2) + jnp.sum(vert**2)) == 8.0


def test_double_sum_matches_on_random_displacement():
    rng = np.random.default_rng(1)
    R, C = 3, 4
    cfg = make_config("paper", height=12, width=16, rows=R, cols=C, smooth=0.5)
    X = rng.normal(size=(2, R, C, 2))
    p = uniform_grid(12, 16, R, C)
    V = p + X
    want = 0.0
    for t in range(2):
        for r in range(R):
            for c in range(C):
                for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < R and 0 <= cc < C:
                        d = (V[t, r, c] - V[t, rr, cc]) - (p[r, c] - p[rr, cc])
                        want += 0.5 * np.sum(d * d)
    horiz, vert = smoothness_residual(jnp.asarray(X, jnp.float32), cfg)
    got = float(jnp.sum(horiz**2) + jnp.sum(vert**2))
    np.testing.assert_allclose(got, want, rtol=1e-5)


def test_translation_costs_nothing():
    # on the displacement (not ||v_i - v_j||^2 as printed), a shifted mesh is free
    X = jnp.broadcast_to(jnp.array([3.0, -2.0]), (1, 2, 2, 2))
    horiz, vert = smoothness_residual(X, CFG)
    assert float(jnp.max(jnp.abs(horiz))) == 0.0 and float(jnp.max(jnp.abs(vert))) == 0.0
