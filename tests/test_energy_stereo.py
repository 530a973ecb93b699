"""stereographic_points (Eq. stereo): r_u = r0 tan(0.5 atan(r_p / f)) about the centre
(W/2, H/2)."""

import math

import numpy as np
import pytest

from jaxwarp.projection import stereographic_mesh, stereographic_points, uniform_grid

# 16 x 12 px, f = 8 px: d = min(W, H) = 12, d / 2f = 3/4, a 3-4-5 triangle, so
# tan(0.5 atan(3/4)) = sin / (1 + cos) = 0.6 / 1.8 = 1/3 and r0 = d / (2 * 1/3) = 18.
H, W, F = 12, 16, 8.0
CENTRE = np.array([8.0, 6.0])


def test_radius_kept_at_half_the_short_side():
    # r_p = d/2 = 6: r_u = 18 tan(0.5 atan(6/8)) = 18 / 3 = 6, in every direction
    phi = np.linspace(0.0, 2 * np.pi, 7, endpoint=False)
    pts = CENTRE + 6.0 * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    np.testing.assert_allclose(stereographic_points(pts, H, W, F), pts, atol=1e-12)
    # (8, 0), the middle of the top edge, and (2, 6) are at r_p = 6 too
    np.testing.assert_allclose(stereographic_points(np.array([[8.0, 0.0], [2.0, 6.0]]), H, W, F),
                               [[8.0, 0.0], [2.0, 6.0]], atol=1e-12)


def test_centre_maps_to_itself():
    np.testing.assert_array_equal(stereographic_points(CENTRE, H, W, F), CENTRE)
    # and it is continuous there: near the centre the scale tends to r0 / 2f = 18 / 16
    near = stereographic_points(CENTRE + [1e-7, 0.0], H, W, F)
    np.testing.assert_allclose(near - CENTRE, [18.0 / 16.0 * 1e-7, 0.0], rtol=1e-6)


def test_direction_from_centre_is_kept():
    rng = np.random.default_rng(0)
    pts = rng.uniform([0, 0], [W, H], size=(20, 2))
    rel_in = pts - CENTRE
    rel_out = stereographic_points(pts, H, W, F) - CENTRE
    cross = rel_in[:, 0] * rel_out[:, 1] - rel_in[:, 1] * rel_out[:, 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)
    assert np.all(np.sum(rel_in * rel_out, axis=-1) > 0)


def test_hand_value_at_the_corner():
    # corner (16, 12): rel (8, 6), r_p = 10, x = r_p / f = 1.25.
    # tan(0.5 atan x) = (sqrt(1 + x^2) - 1) / x = (1.6007810593582121 - 1) / 1.25 = 0.48062484748657
    # r_u = 18 * 0.48062484748657 = 8.65124725475825, ratio 0.865124725475825
    # -> (8 + 8 * 0.8651247, 6 + 6 * 0.8651247) = (14.9209978038066, 11.1907483528550)
    out = stereographic_points(np.array([16.0, 12.0]), H, W, F)
    np.testing.assert_allclose(out, [14.920997803806603, 11.190748352854952], rtol=1e-12)
    # and the same from the formula, for a second focal length:
    # f = 20, r0 = 12 / (2 tan(0.5 atan(0.3)))
    f = 20.0
    r0 = 12.0 / (2.0 * math.tan(0.5 * math.atan(12.0 / (2 * f))))
    r_u = r0 * math.tan(0.5 * math.atan(10.0 / f))
    np.testing.assert_allclose(stereographic_points(np.array([16.0, 12.0]), H, W, f),
                               CENTRE + np.array([8.0, 6.0]) * r_u / 10.0, rtol=1e-12)


def test_mesh_is_the_points_of_the_grid():
    # a 3 x 3 grid on 16 x 12: x in {0, 8, 16}, y in {0, 6, 12}
    grid = uniform_grid(H, W, 3, 3)
    mesh = stereographic_mesh(grid, H, W, F)
    assert mesh.shape == (3, 3, 2)
    np.testing.assert_array_equal(mesh, stereographic_points(grid, H, W, F))
    # the centre vertex (8, 6) stays, (8, 0) is at r_p = 6 and stays, the corners (r_p = 10)
    # move in to r_u = 8.65124725475825
    np.testing.assert_array_equal(mesh[1, 1], CENTRE)
    np.testing.assert_allclose(mesh[0, 1], [8.0, 0.0], atol=1e-12)
    r_corner = np.linalg.norm(mesh[[0, 0, 2, 2], [0, 2, 0, 2]] - CENTRE, axis=-1)
    np.testing.assert_allclose(r_corner, 8.65124725475825, rtol=1e-12)


@pytest.mark.parametrize("focal", [0.0, -3.0, float("nan"), float("inf")])
def test_bad_focal_is_rejected(focal):
    with pytest.raises(ValueError, match="focal"):
        stereographic_points(CENTRE, H, W, focal)
