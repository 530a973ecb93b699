"""scale_residual (Eq. face_term, second part): sqrt(lambda_f w_s) (a_k - 1), and the pin
theta = identity of empty face slots."""

import jax.numpy as jnp
import numpy as np

from jaxwarp.energy import scale_residual

H, W, R, C = 12, 16, 2, 2


def test_scale_of_a_present_face(make_block):
    # slot 0 holds a face: fscale = lambda_f * w_s = 4 * 1 -> sqrt = 2, fempty = 0
    block = make_block(H, W, R, C, F=2, fscale=np.array([[4.0, 0.0]]),
                       fempty=np.array([[0.0, 1.0]]))
    theta = jnp.asarray([[[1.5, 0.3, 2.0, -1.0], [1.0, 0.0, 0.0, 0.0]]], jnp.float32)
    res = np.asarray(scale_residual(theta, block))
    assert res.shape == (1, 2, 5)  # (a - 1) and the 4 pin entries
    # 2 * (1.5 - 1) = 1; b and t of a present face are free: its pin entries are 0
    np.testing.assert_allclose(res[0, 0], [1.0, 0.0, 0.0, 0.0, 0.0])
    # the empty slot at identity costs nothing
    np.testing.assert_array_equal(res[0, 1], 0.0)


def test_empty_slot_is_pinned_to_identity(make_block):
    block = make_block(H, W, R, C, F=1, fscale=np.zeros((1, 1)), fempty=np.ones((1, 1)))
    theta = jnp.asarray([[[2.0, 0.5, 1.0, -1.0]]], jnp.float32)
    res = np.asarray(scale_residual(theta, block))[0, 0]
    # no scale term (fscale 0); the pin is theta - (1, 0, 0, 0) = (1, 0.5, 1, -1)
    np.testing.assert_allclose(res, [0.0, 1.0, 0.5, 1.0, -1.0])
