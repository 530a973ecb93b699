"""face_residual (Eq. face_term, first part): sqrt(lambda_f w_k m_ki) (v_i - target_i), with the
similarity written about the face centre: target_i = S (u_i - u_bar) + u_bar + t."""

import jax.numpy as jnp
import numpy as np

from jaxwarp.energy import face_residual, similarity_target

# 2 x 2 vertices on 16 x 12: p = (0,0), (16,0), (0,12), (16,12); one face slot centred at (8, 6)
H, W, R, C = 12, 16, 2, 2
CEN = np.array([[[8.0, 6.0]]])  # (T=1, F=1, 2)
FW4 = np.full((1, 1, R, C), 4.0)  # lambda_f w_k m_ki = 4 everywhere: sqrt = 2
X0 = jnp.zeros((1, R, C, 2))


def _theta(a, b, tx, ty):
    return jnp.asarray([[[a, b, tx, ty]]], jnp.float32)


def test_identity_similarity_on_the_grid_is_free(make_block):
    block = make_block(H, W, R, C, fw=FW4, fcen=CEN, fempty=np.zeros((1, 1)))
    res = face_residual(X0, _theta(1.0, 0.0, 0.0, 0.0), block)
    assert res.shape == (1, 1, R, C, 2)
    np.testing.assert_array_equal(np.asarray(res), 0.0)


def test_scale_about_the_centre(make_block):
    block = make_block(H, W, R, C, fw=FW4, fcen=CEN, fempty=np.zeros((1, 1)))
    res = np.asarray(face_residual(X0, _theta(2.0, 0.0, 0.0, 0.0), block))[0, 0]
    # vertex (0,0): u - u_bar = (-8, -6), target = 2 (-8, -6) + (8, 6) = (-8, -6),
    # v - target = (8, 6), times 2 -> (16, 12); vertex (1,1): target (24, 18) -> (-16, -12)
    np.testing.assert_allclose(res[0, 0], [16.0, 12.0])
    np.testing.assert_allclose(res[1, 1], [-16.0, -12.0])
    # vertex (0,1) = (16, 0): u - u_bar = (8, -6) -> target (24, -6), v - target = (-8, 6) -> x2
    np.testing.assert_allclose(res[0, 1], [-16.0, 12.0])


def test_rotation_part(make_block):
    block = make_block(H, W, R, C, fw=FW4, fcen=CEN, fempty=np.zeros((1, 1)))
    res = np.asarray(face_residual(X0, _theta(0.0, 1.0, 0.0, 0.0), block))[0, 0]
    # S = [[0, 1], [-1, 0]]; vertex (0,0): S (-8, -6) = (-6, 8), target = (2, 14),
    # v - target = (-2, -14), times 2 -> (-4, -28)
    np.testing.assert_allclose(res[0, 0], [-4.0, -28.0])


def test_translation_and_stereographic_target(make_block):
    # u = p + dstereo: vertex (0,0) has u = (1, 1); the target is u + t with S = I
    dst = np.zeros((1, R, C, 2))
    dst[0, 0, 0] = (1.0, 1.0)
    block = make_block(H, W, R, C, fw=FW4, fcen=CEN, fempty=np.zeros((1, 1)), dstereo=dst)
    X = np.zeros((1, R, C, 2))
    X[0, 0, 0] = (0.5, 0.0)  # v = (0.5, 0)
    res = np.asarray(face_residual(jnp.asarray(X, jnp.float32), _theta(1.0, 0.0, 1.5, -0.5), block))
    # (0,0): v - (u + t) = (0.5, 0) - (2.5, 0.5) = (-2, -0.5) -> (-4, -1)
    np.testing.assert_allclose(res[0, 0, 0, 0], [-4.0, -1.0])
    # (1,1): v - (p + t) = -(1.5, -0.5) -> (-3, 1)
    np.testing.assert_allclose(res[0, 0, 1, 1], [-3.0, 1.0])


def test_weight_is_per_vertex(make_block):
    # fw = lambda_f w_k m_ki: the residual is sqrt(fw) times the offset, 0 outside the region
    fw = np.array([[[[4.0, 1.0], [0.0, 0.25]]]])
    block = make_block(H, W, R, C, fw=fw, fcen=CEN, fempty=np.zeros((1, 1)))
    res = np.asarray(face_residual(X0, _theta(1.0, 0.0, 1.0, 0.0), block))[0, 0]
    # offset v - target = -t = (-1, 0) everywhere
    np.testing.assert_allclose(res[..., 0], [[-2.0, -1.0], [0.0, -0.5]])
    np.testing.assert_array_equal(res[..., 1], 0.0)


def test_about_the_centre_is_the_paper_similarity():
    # target = S (u - u_bar) + u_bar + t = S u + t_paper with t_paper = t + u_bar - S u_bar
    rng = np.random.default_rng(4)
    u = rng.uniform(0, 16, size=(1, R, C, 2))
    cen = np.array([[[5.0, 7.0]]])
    a, b, tx, ty = 0.9, 0.2, 1.0, -2.0
    got = np.asarray(similarity_target(jnp.asarray([[[a, b, tx, ty]]]), jnp.asarray(u),
                                       jnp.asarray(cen)))[0, 0]
    S = np.array([[a, b], [-b, a]])
    t_paper = np.array([tx, ty]) + cen[0, 0] - S @ cen[0, 0]
    want = u[0] @ S.T + t_paper
    np.testing.assert_allclose(got, want, rtol=1e-5)


def test_zero_on_a_similarity_of_the_stereographic_mesh(make_block):
    rng = np.random.default_rng(5)
    dst = rng.normal(size=(2, R, C, 2))
    cen = np.array([[[7.0, 5.0], [9.0, 6.0]], [[8.0, 6.0], [1.0, 2.0]]])
    theta = jnp.asarray(rng.normal([1, 0, 0, 0], 0.2, size=(2, 2, 4)), jnp.float32)
    block = make_block(H, W, R, C, T=2, F=2, fw=np.ones((2, 2, R, C)), fcen=cen, dstereo=dst,
                       fempty=np.zeros((2, 2)))
    # put the mesh exactly on slot 0's target: slot 0's residual vanishes, slot 1's does not
    target = similarity_target(theta, block.grid + block.dstereo, block.fcen)
    X = target[:, 0] - block.grid
    res = np.asarray(face_residual(X, theta, block))
    np.testing.assert_allclose(res[:, 0], 0.0, atol=1e-5)
    assert np.min(np.abs(res[:, 1]).max(axis=(1, 2, 3))) > 0.1
