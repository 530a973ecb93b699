"""edge_bending_residual (Eq. grid_edge_bending_term): sqrt(2 lambda_e) (v_i - v_j) x e_ij."""

import jax.numpy as jnp
import numpy as np

from jaxwarp import make_config
from jaxwarp.energy import edge_bending_residual
from jaxwarp.projection import uniform_grid

# 2 x 2 vertices on a 16 x 12 frame; the paper's lambda_e = 2: sqrt(2 lambda_e) = 2.
CFG = make_config("paper", height=12, width=16, rows=2, cols=2)


def test_dy_on_a_horizontal_edge():
    X = np.zeros((1, 2, 2, 2))
    X[0, 0, 1] = (0.0, 0.5)  # vertex (0, 1) moved down by dy = 0.5
    horiz, vert = edge_bending_residual(jnp.asarray(X, jnp.float32), CFG)
    assert horiz.shape == (1, 2, 1) and vert.shape == (1, 1, 2)
    # edge (0,0)-(0,1), e = (1, 0): (v01 - v00) x e = -(dy01 - dy00) = -0.5, times 2 -> -1
    np.testing.assert_array_equal(np.asarray(horiz)[0, :, 0], [-1.0, 0.0])
    # the vertical edge (0,1)-(1,1) has e = (0, 1): a dy along it is not bending
    np.testing.assert_array_equal(np.asarray(vert), 0.0)


def test_dx_on_a_vertical_edge():
    X = np.zeros((1, 2, 2, 2))
    X[0, 1, 1] = (0.25, 0.0)  # vertex (1, 1) moved right by dx = 0.25
    horiz, vert = edge_bending_residual(jnp.asarray(X, jnp.float32), CFG)
    # edge (0,1)-(1,1), e = (0, 1): (v11 - v01) x e = dx11 - dx01 = 0.25, times 2 -> 0.5
    np.testing.assert_array_equal(np.asarray(vert)[0, 0], [0.0, 0.5])
    # stretching the horizontal edge (1,0)-(1,1) along itself is not bending
    np.testing.assert_array_equal(np.asarray(horiz), 0.0)


def test_matches_the_cross_products_of_the_paper():
    # E_e = sum_i sum_{j in N(i)} ((v_i - v_j) x e_ij)^2, e_ij the unit vector along p_i - p_j,
    # computed on the absolute positions
    rng = np.random.default_rng(2)
    R, C = 3, 4
    cfg = make_config("paper", height=12, width=16, rows=R, cols=C, edge=0.75)
    X = rng.normal(size=(1, R, C, 2))
    p = uniform_grid(12, 16, R, C)
    V = p + X
    want = 0.0
    for r in range(R):
        for c in range(C):
            for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < R and 0 <= cc < C:
                    e = p[r, c] - p[rr, cc]
                    e = e / np.linalg.norm(e)
                    d = V[0, r, c] - V[0, rr, cc]
                    want += cfg.edge * (d[0] * e[1] - d[1] * e[0]) ** 2
    horiz, vert = edge_bending_residual(jnp.asarray(X, jnp.float32), cfg)
    np.testing.assert_allclose(float(jnp.sum(horiz**2) + jnp.sum(vert**2)), want, rtol=1e-5)


def test_rigid_translation_and_uniform_stretch_cost_nothing():
    p = uniform_grid(12, 16, 2, 2)
    X = 0.1 * p + np.array([2.0, -1.0])  # scale by 1.1 about the origin, then shift
    horiz, vert = edge_bending_residual(jnp.asarray(X[None], jnp.float32), CFG)
    np.testing.assert_allclose(np.asarray(horiz), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(vert), 0.0, atol=1e-6)
