"""split_segments: pieces per quad with bilinear coefficient differences k, and the unit normal."""

import numpy as np
import pytest

from jaxwarp.energy import bilinear_weights, split_segments
from jaxwarp.projection import uniform_grid

H, W = 12, 16


def _Qk(grid, quad, coef):
    """Q_q k for every piece, on a given mesh (R, C, 2)."""
    out = []
    for (r, c), k in zip(quad, coef):
        corners = grid[[r, r, r + 1, r + 1], [c, c + 1, c, c + 1]]  # 0: (r,c) 1: (r,c+1) 2, 3
        out.append(k @ corners)
    return np.array(out)


def test_bilinear_weights_corners_and_centre():
    np.testing.assert_array_equal(bilinear_weights(np.array(0.0), np.array(0.0)), [1, 0, 0, 0])
    np.testing.assert_array_equal(bilinear_weights(np.array(1.0), np.array(0.0)), [0, 1, 0, 0])
    np.testing.assert_array_equal(bilinear_weights(np.array(0.0), np.array(1.0)), [0, 0, 1, 0])
    np.testing.assert_array_equal(bilinear_weights(np.array(0.5), np.array(0.5)), [0.25] * 4)


def test_horizontal_segment_across_two_cells():
    # 2 rows x 3 cols: cells 8 x 12 px. (2, 6)-(14, 6) crosses x = 8.
    # piece 0, quad (0,0): (s, t) from (0.25, 0.5) to (1, 0.5):
    #   k = (0, 0.5, 0, 0.5) - (0.375, 0.125, 0.375, 0.125) = (-0.375, 0.375, -0.375, 0.375)
    # piece 1, quad (0,1): (0, 0.5) to (0.75, 0.5):
    #   k = (0.125, 0.375, 0.125, 0.375) - (0.5, 0, 0.5, 0) = (-0.375, 0.375, -0.375, 0.375)
    quad, coef, normal = split_segments(np.array([[2.0, 6.0, 14.0, 6.0]]), H, W, 2, 3)
    np.testing.assert_array_equal(quad, [[0, 0], [0, 1]])
    np.testing.assert_allclose(coef, [[-0.375, 0.375, -0.375, 0.375]] * 2, atol=1e-12)
    np.testing.assert_allclose(normal, [[0.0, 1.0]] * 2, atol=1e-12)
    # on the undeformed grid, Q_P k = p_b - p_a: (6, 0) each, (12, 0) in all
    qk = _Qk(uniform_grid(H, W, 2, 3), quad, coef)
    np.testing.assert_allclose(qk, [[6.0, 0.0], [6.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(qk.sum(axis=0), [12.0, 0.0], atol=1e-12)


def test_diagonal_segment_reproduced_piece_by_piece():
    # (1, 1)-(13, 10): d = (12, 9), |d| = 15, normal (-9, 12) / 15 = (-0.6, 0.8)
    seg = np.array([[1.0, 1.0, 13.0, 10.0]])
    R, C = 4, 5  # cells 4 x 4
    quad, coef, normal = split_segments(seg, H, W, R, C)
    grid = uniform_grid(H, W, R, C)
    qk = _Qk(grid, quad, coef)
    np.testing.assert_allclose(qk.sum(axis=0), [12.0, 9.0], atol=1e-12)
    np.testing.assert_allclose(qk[:, 0] * 9.0 - qk[:, 1] * 12.0, 0.0, atol=1e-12)  # all along d
    assert np.all(qk[:, 0] > 0)
    np.testing.assert_allclose(normal, np.tile([-0.6, 0.8], (len(quad), 1)), atol=1e-12)
    # the k of a piece sum to 0 (both ends have weights summing to 1)
    np.testing.assert_allclose(coef.sum(axis=1), 0.0, atol=1e-12)
    # x = 4, 8, 12 and y = 4, 8 cut it: 6 pieces (no crossing at a vertex)
    assert len(quad) == 6
    assert np.all((quad >= 0) & (quad <= [R - 2, C - 2]))


def test_normal_is_unit_and_perpendicular():
    rng = np.random.default_rng(7)
    segs = rng.uniform([0, 0, 0, 0], [W, H, W, H], size=(5, 4))
    for seg in segs:
        _, _, normal = split_segments(seg[None], H, W, 3, 4)
        d = seg[2:] - seg[:2]
        np.testing.assert_allclose(np.linalg.norm(normal, axis=1), 1.0, rtol=1e-12)
        np.testing.assert_allclose(normal @ d, 0.0, atol=1e-9)


def test_clipped_to_the_frame():
    # (-8, 6)-(8, 6) on one 16 x 12 quad is clipped to (0, 6)-(8, 6):
    # (s, t) from (0, 0.5) to (0.5, 0.5): k = (0.25, 0.25, 0.25, 0.25) - (0.5, 0, 0.5, 0)
    quad, coef, _ = split_segments(np.array([[-8.0, 6.0, 8.0, 6.0]]), H, W, 2, 2)
    np.testing.assert_array_equal(quad, [[0, 0]])
    np.testing.assert_allclose(coef, [[-0.25, 0.25, -0.25, 0.25]], atol=1e-12)
    np.testing.assert_allclose(_Qk(uniform_grid(H, W, 2, 2), quad, coef), [[8.0, 0.0]], atol=1e-12)
    # a diagonal through the corner region: (-4, -3)-(20, 15) clips to (0, 0)-(16, 12)
    quad, coef, _ = split_segments(np.array([[-4.0, -3.0, 20.0, 15.0]]), H, W, 2, 2)
    np.testing.assert_allclose(_Qk(uniform_grid(H, W, 2, 2), quad, coef).sum(0), [16.0, 12.0],
                               atol=1e-12)


@pytest.mark.parametrize("seg", [
    [20.0, 6.0, 30.0, 6.0],  # right of the frame
    [-5.0, -1.0, 30.0, -2.0],  # above it
    [-3.0, 20.0, -1.0, -5.0],  # left of it, spanning its height
    [5.0, 5.0, 5.0, 5.0],  # a point
])
def test_nothing_left(seg):
    quad, coef, normal = split_segments(np.array([seg]), H, W, 3, 3)
    assert quad.shape == (0, 2) and coef.shape == (0, 4) and normal.shape == (0, 2)
    assert quad.dtype == np.int32


def test_no_segments():
    quad, coef, normal = split_segments(np.zeros((0, 4)), H, W, 3, 3)
    assert quad.shape == (0, 2) and coef.shape == (0, 4) and normal.shape == (0, 2)


def test_non_finite_is_rejected():
    with pytest.raises(ValueError, match="non-finite"):
        split_segments(np.array([[0.0, 1.0, np.nan, 3.0]]), H, W, 3, 3)
