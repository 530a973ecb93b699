"""line_bend and line_deviation."""

import numpy as np

from jaxwarp.metrics import line_bend, line_deviation
from jaxwarp.projection import uniform_grid

H, W = 120, 200


def test_line_deviation_hand_worked():
    # Points (0,0), (1,1), (2,1), (3,0): centred x and y are uncorrelated and x spreads more, so the
    # TLS line is y = 1/2 and every point is 1/2 from it.
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 1.0], [3.0, 0.0]])
    np.testing.assert_allclose(line_deviation(pts), 0.5)
    np.testing.assert_allclose(line_deviation(np.array([[0.0, 1.0], [5.0, 6.0], [9.0, 10.0]])), 0.0, atol=1e-12)


def _parabola_mesh(sag, cols=33):
    """y += sag * (1 - t^2), t = 2 x / W - 1: a horizontal line bows down by `sag` in the middle."""
    g = uniform_grid(H, W, 9, cols)
    t = 2 * g[..., 0] / W - 1
    return g + np.stack([np.zeros_like(t), sag * (1 - t**2)], axis=-1)


def _horizontal_line(y, n=4001):
    return np.stack([np.linspace(0, W, n), np.full(n, y)], axis=-1)


def test_parabola_sag():
    # The warped line is the vertex polyline of sag (1 - t^2); vertex spacing h = 2 / (cols - 1) in t.
    # Its mean height is sag (2/3 - h^2/6) (trapezoid rule), the TLS line is horizontal through it, so
    # the largest distance is at the ends: sag (2/3 - h^2/6). (Uniform samples with both ends bias the
    # mean by about sag / n.)
    sag, cols = 6.0, 33
    h = 2 / (cols - 1)
    out = line_bend(_parabola_mesh(sag, cols)[None], H, W, [[_horizontal_line(60.0)]])
    np.testing.assert_allclose(out["max"], sag * (2 / 3 - h**2 / 6), rtol=1e-3)
    assert out["count"] == 1


def test_identity_lines_are_straight():
    g = uniform_grid(H, W, 5, 7)
    diag = np.stack([np.linspace(10, 190, 200), np.linspace(5, 110, 200)], -1)
    out = line_bend(np.stack([g, g]), H, W, [[diag, _horizontal_line(30.0)], [diag]])
    assert out["count"] == 3 and out["p95"] < 1e-9
    np.testing.assert_array_equal(out["frames"], [0, 0, 1])


def test_lines_near_heads_are_cut():
    # A head of radius 10 at (100, 60) with margin 2 removes x in (80, 120) of the line y = 60;
    # the two 80 px pieces remain, each a straight half of the parabola's polyline.
    mesh = _parabola_mesh(6.0)[None]
    line = _horizontal_line(60.0)
    out = line_bend(mesh, H, W, [[line]], np.array([[[100.0, 60.0]]]), np.array([[10.0]]))
    assert out["count"] == 2
    far = line_bend(mesh, H, W, [[line]], np.array([[[100.0, 10.0]]]), np.array([[10.0]]))
    assert far["count"] == 1  # 50 px > 2 radii away: not cut
    assert out["max"] < far["max"]


def test_no_lines_is_nan():
    out = line_bend(uniform_grid(H, W, 3, 3)[None], H, W, [[]])
    assert out["count"] == 0 and np.isnan(out["p95"]) and np.isnan(out["per_frame"][0])
