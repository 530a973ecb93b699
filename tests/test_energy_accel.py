"""accel_residual: the second-difference term (ours, `Config.accel`), with the two meshes held
before the block, and its weights as `stack_block` folds them."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import accel_residual, accel_weight, frame_data, residuals, stack_block

# 2 x 2 vertices, 16 x 12 px; lambda_a = 4, so sqrt(lambda_a) = 2
H, W, R, C = 12, 16, 2, 2


def _X():
    X = np.zeros((3, R, C, 2))
    X[:, 1, 1, 0] = (0.5, 1.0, 2.0)  # x of vertex (1, 1): second difference 2 - 2 + 0.5 = 0.5
    X[:, 0, 1, 1] = (1.0, 2.0, 3.0)  # y of vertex (0, 1): a steady motion, no second difference
    return jnp.asarray(X, jnp.float32)


def test_inside_the_block(make_block):
    # alink = (0, 0, 4): no frames held before (full mode); only the triple 0, 1, 2
    block = make_block(H, W, R, C, T=3, alink=np.array([0.0, 0.0, 4.0]),
                       prev_x=np.full((R, C, 2), 5.0), prev2_x=np.full((R, C, 2), -3.0))
    res = np.asarray(accel_residual(_X(), block))
    assert res.shape == (3, R, C, 2)
    np.testing.assert_array_equal(res[:2], 0.0)  # the held meshes are ignored: alink 0
    want = np.zeros((R, C, 2))
    want[1, 1, 0] = 2.0 * 0.5  # and the steady motion of vertex (0, 1) costs nothing
    np.testing.assert_array_equal(res[2], want)


def test_the_held_meshes(make_block):
    # frames -2 and -1 held: rows 0 and 1 reach them
    prev2, prev = np.zeros((R, C, 2)), np.zeros((R, C, 2))
    prev2[1, 1, 0], prev[1, 1, 0] = 0.25, 0.25  # vertex (1, 1): x -2..2 = .25 .25 .5 1 2
    prev2[0, 1, 1], prev[0, 1, 1] = -1.0, 0.0  # vertex (0, 1): y = -1 0 1 2 3, steady
    prev[0, 0] = (1.0, 0.0)  # vertex (0, 0) jumps in frame -1 only
    block = make_block(H, W, R, C, T=3, alink=np.full(3, 4.0), prev_x=prev, prev2_x=prev2)
    res = np.asarray(accel_residual(_X(), block)).astype(np.float64)
    want = np.zeros((3, R, C, 2))
    want[:, 1, 1, 0] = 2.0 * np.array([0.5 - 0.5 + 0.25, 1.0 - 1.0 + 0.25, 2.0 - 2.0 + 0.5])
    want[0, 0, 0, 0] = 2.0 * (0.0 - 2.0 * 1.0 + 0.0)  # frame 0: X0 - 2 prev + prev2
    want[1, 0, 0, 0] = 2.0 * (0.0 - 0.0 + 1.0)  # frame 1: X1 - 2 X0 + prev
    np.testing.assert_array_equal(res, want)
    # energy: 4 * (0.25^2 + 0.25^2 + 0.5^2 + 2^2 + 1^2) = 4 * 5.375 = 21.5
    assert float(np.sum(res**2)) == 21.5


def test_absent_without_lambda_a(make_block):
    block = make_block(H, W, R, C, T=3)
    assert block.alink is None and accel_residual(_X(), block) is None
    y = (_X(), jnp.tile(jnp.array([1.0, 0.0, 0.0, 0.0]), (3, 1, 1)))
    with_term = dict(alink=np.full(3, 4.0), prev_x=np.zeros((R, C, 2)),
                     prev2_x=np.zeros((R, C, 2)))
    n0 = len(residuals(y, block, make_config("paper", height=H, width=W, rows=R, cols=C)))
    block_a = make_block(H, W, R, C, T=3, **with_term)
    cfg = make_config("paper", height=H, width=W, rows=R, cols=C)
    out = residuals(y, block_a, cfg)
    assert len(out) == n0 + 1  # the term comes last
    np.testing.assert_array_equal(np.asarray(out[-1]), np.asarray(accel_residual(y[0], block_a)))


@pytest.mark.parametrize("normalise", [False, True])
def test_stack_block_weights(normalise):
    # the triples t-2, t-1, t: from t = 2 without held frames, t = 1 with prev_x, t = 0 with
    # both; padding unlinked; lambda_a per unit area with normalise, as lambda_t
    cfg = make_config("default", height=120, width=160, rows=4, cols=5, normalise=normalise,
                      accel=8.0)
    fds = [frame_data(cfg, 70.0) for _ in range(3)]
    w = accel_weight(cfg)
    assert w == (8.0 * (40.0 * 40.0) / 2.5**2 if normalise else 8.0)
    z = np.zeros((4, 5, 2))
    cases = [({}, [0, 0, w, 0]), (dict(prev_x=z), [0, w, w, 0]),
             (dict(prev_x=z, prev2_x=z), [w, w, w, 0]), (dict(prev2_x=z), [0, 0, w, 0])]
    for kw, want in cases:
        b = stack_block(cfg, fds, [{}] * 3, T=4, F=2, K=1, dtype=jnp.float64, **kw)
        np.testing.assert_allclose(np.asarray(b.alink), want, rtol=1e-12)
        assert b.prev2_x.shape == (4, 5, 2)
    assert stack_block(cfg, fds, [{}] * 3, T=4, F=2, K=1, temporal=False).alink is None
    off = stack_block(cfg.replace(accel=0.0), fds, [{}] * 3, T=4, F=2, K=1, prev_x=z, prev2_x=z)
    assert off.alink is None and off.prev2_x is None
