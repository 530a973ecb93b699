"""anchor_residual (ours, `Config.anchor`): sqrt(lambda_0) (v_i - p_i) on every vertex."""

import jax.numpy as jnp
import numpy as np

from jaxwarp import make_config
from jaxwarp.energy import anchor_residual, anchor_weight
from jaxwarp.projection import uniform_grid

# 2 x 2 vertices on 10 x 10; lambda_0 = 0.25, so sqrt(lambda_0) = 0.5
CFG = make_config("paper", height=10, width=10, rows=2, cols=2, anchor=0.25)


def test_by_hand_on_one_quad():
    X = np.zeros((1, 2, 2, 2))
    X[0, 0, 0] = (1.0, 0.0)
    X[0, 0, 1] = (0.0, 2.0)
    X[0, 1, 1] = (3.0, 4.0)  # vertex (1, 0) stays on the grid
    r = np.asarray(anchor_residual(jnp.asarray(X, jnp.float32), CFG))
    assert r.shape == (1, 2, 2, 2)
    np.testing.assert_array_equal(r[0, 0, 0], [0.5, 0.0])
    np.testing.assert_array_equal(r[0, 1, 1], [1.5, 2.0])
    np.testing.assert_array_equal(r[0, 1, 0], [0.0, 0.0])
    # energy: 0.25 * (1 + 4 + 0 + 25) = 7.5
    assert float(np.sum(r ** 2)) == 7.5


def test_is_the_distance_to_the_input_positions():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(3, 2, 2, 2))
    V = uniform_grid(10, 10, 2, 2) + X  # output positions; p_i the grid
    r = np.asarray(anchor_residual(jnp.asarray(X), CFG))
    np.testing.assert_allclose(np.sum(r ** 2), 0.25 * np.sum((V - uniform_grid(10, 10, 2, 2)) ** 2),
                               rtol=1e-6)


def test_off_in_the_paper_preset():
    cfg = make_config("paper", height=10, width=10, rows=2, cols=2)
    assert cfg.anchor == 0.0
    X = jnp.ones((1, 2, 2, 2))
    assert float(jnp.abs(anchor_residual(X, cfg)).max()) == 0.0


def test_per_unit_area_with_normalise():
    # the default mesh at 640 x 480 has 10 px cells, the unit u: each vertex weighs lambda_0;
    # a mesh twice as dense (5 px cells) weighs each vertex a quarter of it
    cfg = make_config("default", height=480, width=640, anchor=0.2)
    assert cfg.normalise and (cfg.rows, cfg.cols) == (49, 65)
    assert anchor_weight(cfg) == 0.2
    dense = cfg.replace(rows=97, cols=129)
    assert abs(anchor_weight(dense) - 0.05) < 1e-12
    assert anchor_weight(cfg.replace(normalise=False, rows=97, cols=129)) == 0.2
