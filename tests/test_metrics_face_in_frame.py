"""face_error counts only the landmarks inside the frame, and similarity_residual's weights."""

import numpy as np

from jaxwarp.metrics import face_error, similarity_residual
from jaxwarp.projection import stereographic_points, uniform_grid

H, W = 120, 160


def test_weights_leave_points_out():
    z = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]])
    w = z.copy()
    w[3] = (9.0, -3.0)  # the last point breaks the similarity
    assert similarity_residual(z, w) > 0.5
    np.testing.assert_allclose(similarity_residual(z, w, [1, 1, 1, 0]), 0.0, atol=1e-12)
    # weight 2 on a point counts it twice
    np.testing.assert_allclose(similarity_residual(z, w, [1, 1, 1, 2]),
                               similarity_residual(np.concatenate([z, z[3:]]),
                                                   np.concatenate([w, w[3:]])), rtol=1e-12)
    assert np.isnan(similarity_residual(z, w, [0, 0, 0, 0]))


def _ring(c, r, n=12):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.concatenate([[c], c + r * np.stack([np.cos(t), np.sin(t)], -1)])


def test_landmarks_beyond_the_edge_do_not_count():
    # a head half out of the frame on the left; a mesh that is the identity inside the frame
    # and would move extrapolated points far: its error only sees the points inside
    focal = 80.0
    lm = _ring(np.array([2.0, 60.0]), 20.0)[None, None]  # 13 points, 6 of them at x < 0
    st = stereographic_points(lm, H, W, focal)
    inside = lm[0, 0, :, 0] >= 0
    assert 6 <= inside.sum() < 13
    grid = uniform_grid(H, W, 13, 17)
    fe = face_error(grid[None], H, W, lm, st, np.array([[20.0]]), np.ones((1, 1), bool))
    want = similarity_residual(lm[0, 0, inside], st[0, 0, inside]) / 20.0
    np.testing.assert_allclose(fe["perspective"][0, 0], want, rtol=1e-12)
    np.testing.assert_allclose(fe["ratio"], 1.0, rtol=1e-12)
    # with too few points in the frame the head does not count
    out = face_error(grid[None], H, W, lm, st, np.array([[20.0]]), np.ones((1, 1), bool),
                     min_landmarks=int(inside.sum()) + 1)
    assert np.isnan(out["ratio"]) and np.isnan(out["perspective"][0, 0])
