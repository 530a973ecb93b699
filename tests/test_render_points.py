"""warp_points / invert_points on hand-worked meshes."""

import numpy as np
import pytest

from jaxwarp.projection import uniform_grid
from jaxwarp.render import invert_points, warp_jacobian, warp_points

# One cell on a 4 x 2 image: vertices (0,0) (4,0) / (0,2) (4,2); the bottom-right one moved to (6,4).
TINY = np.array([[[0.0, 0.0], [4.0, 0.0]], [[0.0, 2.0], [6.0, 4.0]]])


def test_vertices_map_to_mesh():
    grid = uniform_grid(2, 4, 2, 2)
    np.testing.assert_allclose(warp_points(TINY, 2, 4, grid), TINY)


def test_cell_centre_is_vertex_mean():
    # a = b = 1/2: F = (P00 + P01 + P10 + P11) / 4 = (10, 6) / 4.
    np.testing.assert_allclose(warp_points(TINY, 2, 4, [2.0, 1.0]), [2.5, 1.5])


def test_point_on_bottom_edge():
    # (1, 2): a = 1/4, b = 1: F = 3/4 (0, 2) + 1/4 (6, 4) = (1.5, 2.5).
    np.testing.assert_allclose(warp_points(TINY, 2, 4, [1.0, 2.0]), [1.5, 2.5])


def test_outside_uses_border_cell_extension():
    # (8, 1): a = 2, b = 1/2. Ea = (4, 0), Eb = (0, 2), twist T = (6,4) - (0,2) - (4,0) + (0,0) = (2, 2).
    # F = a Ea + b Eb + a b T = (8, 0) + (0, 1) + (2, 2) = (10, 3).
    np.testing.assert_allclose(warp_points(TINY, 2, 4, [8.0, 1.0]), [10.0, 3.0])


def test_jacobian_of_tiny_cell():
    # At (2, 1): dF/da = Ea + b T = (5, 1), dF/db = Eb + a T = (1, 3); gx = 4, gy = 2.
    jac = warp_jacobian(TINY, 2, 4, [2.0, 1.0])
    np.testing.assert_allclose(jac, [[5 / 4, 1 / 2], [1 / 4, 3 / 2]])


def test_identity_mesh_and_batch_shape():
    grid = uniform_grid(30, 40, 4, 5)
    pts = np.random.default_rng(0).uniform(-10, 50, (3, 7, 2))
    out = warp_points(grid, 30, 40, pts)
    assert out.shape == (3, 7, 2)
    np.testing.assert_allclose(out, pts, atol=1e-12)


def test_affine_mesh_is_affine_everywhere():
    a = np.array([[1.1, 0.2], [-0.15, 0.9]])
    t = np.array([3.0, -2.0])
    grid = uniform_grid(60, 80, 5, 6)
    mesh = grid @ a.T + t
    pts = np.random.default_rng(1).uniform(-30, 110, (200, 2))
    np.testing.assert_allclose(warp_points(mesh, 60, 80, pts), pts @ a.T + t, atol=1e-10)


def test_continuous_across_cell_edges():
    rng = np.random.default_rng(2)
    grid = uniform_grid(40, 60, 3, 4)
    mesh = grid + rng.normal(0, 2, grid.shape)
    x_edge = 20.0  # interior vertical grid line (gx = 20)
    y = rng.uniform(0, 40, 50)
    left = warp_points(mesh, 40, 60, np.stack([np.full(50, x_edge - 1e-9), y], -1))
    right = warp_points(mesh, 40, 60, np.stack([np.full(50, x_edge + 1e-9), y], -1))
    np.testing.assert_allclose(left, right, atol=1e-6)


def test_invert_points_roundtrip():
    grid = uniform_grid(120, 160, 7, 9)
    x, y = grid[..., 0] / 160, grid[..., 1] / 120
    mesh = grid + np.stack([6 * np.sin(3 * y) * x, 4 * np.cos(2 * x) * y], axis=-1)
    src = np.random.default_rng(3).uniform(0, [160, 120], (500, 2))
    back = invert_points(mesh, 120, 160, warp_points(mesh, 120, 160, src))
    np.testing.assert_allclose(back, src, atol=1e-6)


def test_bad_mesh_rejected():
    with pytest.raises(ValueError):
        warp_points(np.zeros((1, 3, 2)), 10, 10, [0.0, 0.0])
