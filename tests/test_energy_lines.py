"""line_residual (Eq. single_line_term at the optimal s): sqrt(lambda_l) n_hat . (X_q k), one row
per piece, grouped by quad (K rows per quad)."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, line_residual, rows_bucket, stack_block
from jaxwarp.projection import uniform_grid

# lambda_l = 64 (paper): sqrt = 8. 16 x 12 px, focal irrelevant here.
H, W = 12, 16
CFG2 = make_config("paper", height=H, width=W, rows=2, cols=2)  # one quad, 16 x 12
CFG3 = make_config("paper", height=H, width=W, rows=3, cols=3)  # four quads, 8 x 6


def _block(cfg, segments, K=None, lines=True):
    fd = frame_data(cfg, 20.0, [], None, np.array(segments, dtype=np.float64))
    K = rows_bucket([fd]) if K is None else K
    return stack_block(cfg, [fd], [{}], 1, 2, K, lines=lines), fd


def _paper_energy(cfg, fd, X):
    """lambda_l sum ||l - s* l_hat||^2, s* = (l_hat . l) / |l_hat|^2, l = Q_V k, l_hat = Q_P k."""
    P = uniform_grid(cfg.height, cfg.width, cfg.rows, cfg.cols)
    total = 0.0
    for (r, c), k in zip(fd.line_quad, fd.line_coef):
        idx = ([r, r, r + 1, r + 1], [c, c + 1, c, c + 1])
        l_hat, l = k @ P[idx], k @ (P + X)[idx]
        s = (l_hat @ l) / (l_hat @ l_hat)
        total += cfg.line * np.sum((l - s * l_hat) ** 2)
    return total


def test_packing_of_one_piece():
    # (4, 6)-(12, 6) in the single quad: pa at (s, t) = (0.25, 0.5), pb at (0.75, 0.5);
    # k = w(pb) - w(pa) = (0.125, 0.375, 0.125, 0.375) - (0.375, 0.125, 0.375, 0.125)
    #   = (-0.25, 0.25, -0.25, 0.25); n = (-dy, dx) / |d| = (0, 1)
    block, fd = _block(CFG2, [[4.0, 6.0, 12.0, 6.0]])
    assert fd.num_pieces == 1 and fd.pieces_per_quad == 1
    assert block.line_rows.shape == (1, 1, 1, 1, 8)  # (T, R-1, C-1, K, 8)
    # g = 8 (k kron n) = 8 (k0 n, k1 n, k2 n, k3 n)
    np.testing.assert_allclose(np.asarray(block.line_rows)[0, 0, 0, 0], [0, -2, 0, 2, 0, -2, 0, 2])


def test_bent_by_a_corner_moving_across_the_line():
    block, _ = _block(CFG2, [[4.0, 6.0, 12.0, 6.0]])
    X = np.zeros((1, 2, 2, 2))
    X[0, 0, 1] = (0.0, 2.0)  # corner 1 (top right) down by 2
    res = np.asarray(line_residual(jnp.asarray(X, jnp.float32), block))
    assert res.shape == (1, 1, 1, 1)
    # pb moves by w1(pb) * 2 = 0.75, pa by 0.125 * 2 = 0.25: l = (8, 0.5), n . l = 0.5, times 8 -> 4
    np.testing.assert_allclose(res.ravel(), [4.0])
    # the paper's form: s* = 1, l - s* l_hat = (0, 0.5): 64 * 0.25 = 16 = 4^2
    _, fd = _block(CFG2, [[4.0, 6.0, 12.0, 6.0]])
    np.testing.assert_allclose(_paper_energy(CFG2, fd, X[0]), 16.0, rtol=1e-12)


def test_motion_along_the_line_and_similar_quads_are_free():
    block, _ = _block(CFG2, [[4.0, 6.0, 12.0, 6.0]])
    X = np.zeros((1, 2, 2, 2))
    X[0, 0, 1] = (3.0, 0.0)  # a move along the line only stretches it
    np.testing.assert_allclose(np.asarray(line_residual(jnp.asarray(X, jnp.float32), block)), 0.0)
    p = uniform_grid(H, W, 2, 2)
    X = 0.2 * p + np.array([1.0, -4.0])  # scale and shift the quad
    res = line_residual(jnp.asarray(X[None], jnp.float32), block)
    np.testing.assert_allclose(np.asarray(res), 0.0, atol=1e-5)


def test_pieces_in_other_quads():
    # (4, 3)-(12, 9) on the 3 x 3 grid runs through the vertex (8, 6) = (r=1, c=1): two pieces,
    # quad (0,0): pa (0.5, 0.5) -> pb (1, 1): k = (0,0,0,1) - 0.25 = (-0.25, -0.25, -0.25, 0.75)
    # quad (1,1): pa (0, 0) -> pb (0.5, 0.5): k = 0.25 - (1,0,0,0) = (-0.75, 0.25, 0.25, 0.25)
    # n = (-6, 8) / 10 = (-0.6, 0.8). Move vertex (1,1) by n: it is corner 3 of quad (0,0) and
    # corner 0 of quad (1,1): residuals 8 * 0.75 = 6 and 8 * (-0.75) = -6
    block, fd = _block(CFG3, [[4.0, 3.0, 12.0, 9.0]])
    np.testing.assert_array_equal(fd.line_quad, [[0, 0], [1, 1]])
    np.testing.assert_allclose(fd.line_coef, [[-0.25, -0.25, -0.25, 0.75],
                                              [-0.75, 0.25, 0.25, 0.25]], atol=1e-12)
    X = np.zeros((1, 3, 3, 2))
    X[0, 1, 1] = (-0.6, 0.8)
    res = np.asarray(line_residual(jnp.asarray(X, jnp.float32), block))[0, ..., 0]
    np.testing.assert_allclose(res, [[6.0, 0.0], [0.0, -6.0]], rtol=1e-6, atol=1e-6)


def test_two_pieces_in_one_quad():
    # two crossing lines in quad (0, 0) of the 3 x 3 grid: K = 2 rows there
    block, fd = _block(CFG3, [[1.0, 1.0, 7.0, 5.0], [1.0, 5.0, 7.0, 1.0]])
    assert fd.pieces_per_quad == 2 and block.line_rows.shape[3] == 2
    rng = np.random.default_rng(6)
    X = rng.normal(size=(3, 3, 2))
    res = line_residual(jnp.asarray(X[None], jnp.float32), block)
    np.testing.assert_allclose(float(jnp.sum(res**2)), _paper_energy(CFG3, fd, X), rtol=1e-5)
    # a block with K = 1 cannot hold them
    with pytest.raises(ValueError, match="do not fit"):
        _block(CFG3, [[1.0, 1.0, 7.0, 5.0], [1.0, 5.0, 7.0, 1.0]], K=1)


def test_equals_the_paper_term_with_optimal_scale():
    block, fd = _block(CFG3, [[1.0, 2.0, 15.0, 7.0], [3.0, 11.0, 13.0, 1.0], [0.0, 6.0, 16.0, 6.5]])
    rng = np.random.default_rng(7)
    X = rng.normal(size=(3, 3, 2))
    res = line_residual(jnp.asarray(X[None], jnp.float32), block)
    np.testing.assert_allclose(float(jnp.sum(res**2)), _paper_energy(CFG3, fd, X), rtol=1e-5)


def test_more_than_eight_pieces_in_a_quad_keep_their_energy():
    # 10 short lines in the one quad: K is capped at 8 and the quad's rows are replaced by 8 rows
    # with the same Gram matrix, so the energy is unchanged
    segs = [[1.0 + i, 1.0, 2.0 + 0.5 * i, 11.0] for i in range(10)]
    block, fd = _block(CFG2, segs)
    assert fd.pieces_per_quad == 10 and rows_bucket([fd]) == 8
    assert block.line_rows.shape == (1, 1, 1, 8, 8)
    rng = np.random.default_rng(8)
    for _ in range(3):
        X = rng.normal(size=(2, 2, 2))
        res = line_residual(jnp.asarray(X[None], jnp.float32), block)
        np.testing.assert_allclose(float(jnp.sum(res**2)), _paper_energy(CFG2, fd, X), rtol=1e-4)


def test_rows_bucket():
    fds = [frame_data(CFG3, 20.0, [], None, np.array(s)) for s in (
        np.zeros((0, 4)), [[4.0, 3.0, 12.0, 9.0]], [[1.0, 1.0, 7.0, 5.0], [1.0, 5.0, 7.0, 1.0]],
        [[1.0, 1.0 + 0.5 * i, 7.0, 1.2 + 0.5 * i] for i in range(3)])]
    assert [fd.pieces_per_quad for fd in fds] == [0, 1, 2, 3]
    assert [rows_bucket([fd]) for fd in fds] == [1, 1, 2, 4]
    assert rows_bucket(fds) == 4


def test_per_frame_blocks_drop_the_lines():
    block, _ = _block(CFG2, [[4.0, 6.0, 12.0, 6.0]], lines=False)
    np.testing.assert_array_equal(np.asarray(block.line_rows), 0.0)
