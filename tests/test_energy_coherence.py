"""coherence_residual (Eq. coherence_embedding_term): ||S^n - S^(n-1)||_F^2 + ||t^n - t^(n-1)||^2,
with ||S||_F^2 = 2 (a^2 + b^2): sqrt(2) on a and b."""

import math

import jax.numpy as jnp
import numpy as np

from jaxwarp.energy import coherence_residual

H, W, R, C = 12, 16, 2, 2
S2 = math.sqrt(2.0)
THETA = np.array([
    [[1.1, 0.2, 3.0, -1.0], [1.0, 0.0, 0.0, 0.0]],
    [[1.0, 0.1, 2.0, -1.0], [1.0, 0.0, 0.0, 0.0]],
])  # (T=2, F=2, 4)


def test_link_between_frames(make_block):
    # lambda_c = 4 on slot 0 at frame 1 (the same track in frames 0 and 1); slot 1 unlinked
    block = make_block(H, W, R, C, T=2, F=2, coh=np.array([[0.0, 0.0], [4.0, 0.0]]))
    res = np.asarray(coherence_residual(jnp.asarray(THETA, jnp.float32), block), np.float64)
    assert res.shape == (2, 2, 4)
    np.testing.assert_array_equal(res[0], 0.0)
    np.testing.assert_array_equal(res[1, 1], 0.0)
    # d = theta1 - theta0 = (-0.1, -0.1, -1, 0); 2 * (sqrt2 da, sqrt2 db, dtx, dty)
    np.testing.assert_allclose(res[1, 0], [-0.2 * S2, -0.2 * S2, -2.0, 0.0], rtol=1e-6)
    # the energy by the paper: S1 - S0 = [[-0.1, -0.1], [0.1, -0.1]]: ||.||_F^2 = 0.04, ||dt||^2 = 1
    # -> 4 * 1.04 = 4.16
    dS = np.array([[-0.1, -0.1], [0.1, -0.1]])
    want = 4.0 * (np.sum(dS**2) + 1.0)
    np.testing.assert_allclose(np.sum(res**2), want, rtol=1e-6)
    np.testing.assert_allclose(want, 4.16, rtol=1e-12)


def test_link_to_the_previous_similarities(make_block):
    # coh[0] links frame 0 to prev_theta (window and sequential modes)
    prev = np.array([[1.0, 0.0, 3.5, 0.0], [1.0, 0.0, 0.0, 0.0]])
    block = make_block(H, W, R, C, T=2, F=2, coh=np.array([[9.0, 0.0], [0.0, 0.0]]),
                       prev_theta=prev)
    res = np.asarray(coherence_residual(jnp.asarray(THETA, jnp.float32), block), np.float64)
    # 3 * (sqrt2 * 0.1, sqrt2 * 0.2, 3 - 3.5, -1 - 0) = (0.3 sqrt2, 0.6 sqrt2, -1.5, -3)
    np.testing.assert_allclose(res[0, 0], [0.3 * S2, 0.6 * S2, -1.5, -3.0], rtol=1e-6)
    np.testing.assert_array_equal(res[1], 0.0)
