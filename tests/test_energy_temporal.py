"""temporal_residual (Eq. temporal_term, and Eq. temporal_term_seq through tlink[0] and prev_x)."""

import jax.numpy as jnp
import numpy as np

from jaxwarp.energy import temporal_residual

# 2 x 2 vertices, 16 x 12 px; lambda_t = 16, so sqrt(lambda_t) = 4
H, W, R, C = 12, 16, 2, 2


def _X():
    X = np.zeros((3, R, C, 2))
    X[0, 1, 1] = (0.5, 0.0)
    X[1, 1, 1] = (0.5, 0.0)  # frame 1 = frame 0
    X[2, 1, 1] = (0.0, -0.25)  # frame 2 moves (-0.5, -0.25) from frame 1
    return jnp.asarray(X, jnp.float32)


def test_chain_without_a_previous_mesh(make_block):
    # tlink = (0, 16, 16): frame 0 has no link behind it (full mode)
    block = make_block(H, W, R, C, T=3, tlink=np.array([0.0, 16.0, 16.0]),
                       prev_x=np.full((R, C, 2), 5.0))  # ignored: tlink[0] = 0
    res = np.asarray(temporal_residual(_X(), block))
    assert res.shape == (3, R, C, 2)
    np.testing.assert_array_equal(res[0], 0.0)
    np.testing.assert_array_equal(res[1], 0.0)
    # frame 2: 4 * (X2 - X1) = 4 * (-0.5, -0.25) = (-2, -1) at vertex (1, 1) only
    want = np.zeros((R, C, 2))
    want[1, 1] = (-2.0, -1.0)
    np.testing.assert_array_equal(res[2], want)


def test_fixed_previous_mesh(make_block):
    # Eq. temporal_term_seq: frame 0 is tied to the mesh held fixed before the block
    prev = np.zeros((R, C, 2))
    prev[1, 1] = (0.25, 0.0)
    prev[0, 0] = (0.0, 1.0)
    block = make_block(H, W, R, C, T=3, tlink=np.array([16.0, 16.0, 16.0]), prev_x=prev)
    res = np.asarray(temporal_residual(_X(), block))
    # frame 0: 4 * (X0 - prev): (1,1): 4 * (0.5 - 0.25, 0) = (1, 0); (0,0): 4 * (0, -1) = (0, -4)
    want0 = np.zeros((R, C, 2))
    want0[1, 1] = (1.0, 0.0)
    want0[0, 0] = (0.0, -4.0)
    np.testing.assert_array_equal(res[0], want0)
    np.testing.assert_array_equal(res[1], 0.0)
    # energy: 16 * (0.25^2 + 1^2 + 0.5^2 + 0.25^2) = 16 * 1.375 = 22
    assert float(np.sum(res.astype(np.float64) ** 2)) == 22.0


def test_padded_frames_are_unlinked(make_block):
    # a block of 3 holding 2 frames: tlink = (0, 16, 0); the padded frame 2 is free
    block = make_block(H, W, R, C, T=3, tlink=np.array([0.0, 16.0, 0.0]))
    res = np.asarray(temporal_residual(_X(), block))
    np.testing.assert_array_equal(res[2], 0.0)
