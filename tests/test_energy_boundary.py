"""boundary_residual (Eq. boundary_cost): v_x = 0 / W on the left / right columns, v_y = 0 / H on
the top / bottom rows, sqrt(lambda_b) each."""

import jax.numpy as jnp
import numpy as np

from jaxwarp import make_config
from jaxwarp.energy import boundary_residual
from jaxwarp.projection import uniform_grid

# 3 x 3 vertices on 16 x 12; lambda_b = 9 so sqrt(lambda_b) = 3
CFG = make_config("paper", height=12, width=16, rows=3, cols=3, boundary=9.0)


def test_left_column():
    X = np.zeros((1, 3, 3, 2))
    X[0, :, 0, 0] = (0.5, -1.0, 2.0)  # the left column moved in x
    X[0, 1, 0, 1] = 7.0  # a y move on the left column is not the boundary term's business
    lr, tb = boundary_residual(jnp.asarray(X, jnp.float32), CFG)
    assert lr.shape == (1, 2, 3) and tb.shape == (1, 2, 3)
    # left: 3 * (v_x - 0) = 3 * (0 + X_x) = (1.5, -3, 6); right: 3 * (16 - 16) = 0
    np.testing.assert_array_equal(np.asarray(lr)[0], [[1.5, -3.0, 6.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(np.asarray(tb), 0.0)


def test_top_bottom_and_right():
    X = np.zeros((1, 3, 3, 2))
    X[0, 0, :, 1] = (1.0, 0.0, 0.0)  # corner (0,0) down by 1: top row
    X[0, 2, 1, 1] = -2.0  # bottom middle up by 2: v_y - H = -2
    X[0, 1, 2, 0] = 0.25  # right middle: v_x - W = 0.25
    lr, tb = boundary_residual(jnp.asarray(X, jnp.float32), CFG)
    np.testing.assert_array_equal(np.asarray(lr)[0], [[0.0, 0.0, 0.0], [0.0, 0.75, 0.0]])
    np.testing.assert_array_equal(np.asarray(tb)[0], [[3.0, 0.0, 0.0], [0.0, -6.0, 0.0]])


def test_matches_the_paper_on_absolute_positions():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(2, 3, 3, 2))
    V = uniform_grid(12, 16, 3, 3) + X
    want = 9.0 * (np.sum(V[:, :, 0, 0] ** 2) + np.sum((V[:, :, -1, 0] - 16) ** 2)
                  + np.sum(V[:, 0, :, 1] ** 2) + np.sum((V[:, -1, :, 1] - 12) ** 2))
    lr, tb = boundary_residual(jnp.asarray(X, jnp.float32), CFG)
    np.testing.assert_allclose(float(jnp.sum(lr**2) + jnp.sum(tb**2)), want, rtol=1e-5)


def test_exact_border_has_no_soft_term():
    # with the exact border the solver fixes these coordinates; the soft term weighs nothing
    cfg = make_config("paper", height=12, width=16, rows=3, cols=3, boundary=9.0, border="exact")
    X = np.ones((1, 3, 3, 2))
    lr, tb = boundary_residual(jnp.asarray(X, jnp.float32), cfg)
    assert lr.shape == (1, 2, 3) and tb.shape == (1, 2, 3)
    assert float(jnp.abs(lr).max()) == 0.0 and float(jnp.abs(tb).max()) == 0.0
