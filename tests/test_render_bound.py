"""The a priori bound on the interpolated inverse's error: hand-worked tiny meshes, then the bound
against the true interpolation error on a kinked mesh."""

import cv2
import numpy as np

from jaxwarp.projection import uniform_grid
from jaxwarp.render import invert_points
from jaxwarp.render._bound import _sigma_min, cell_tables, grid_corners, node_cell_bound, ramp_error


def test_sigma_min_of_known_matrices():
    # Columns jx, jy: diag(2, 0.5) -> 0.5; a rotation does not change it; a reflection negates it.
    jx, jy = np.array([2.0, 0.0]), np.array([0.0, 0.5])
    np.testing.assert_allclose(_sigma_min(jx, jy), 0.5)
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(_sigma_min(rot @ jx, rot @ jy), 0.5)
    np.testing.assert_allclose(_sigma_min(jy, jx), -0.5)


def test_ramp_error_by_hand():
    # phi = xi - 1/2 on the unit square: the interpolant of the corners' max(0, phi) = (0, 1/2,
    # 0, 1/2) is xi / 2, against max(0, xi - 1/2): 1/4 on the line xi = 1/2 (the 1-D tent s/4).
    np.testing.assert_allclose(ramp_error(-0.5, 0.5, -0.5, 0.5), 0.25)
    # phi = (xi + eta - 1) / sqrt(2): corner parts (0, 0, 0, 1/sqrt(2)); the interpolant is
    # xi eta / sqrt(2), on the line xi + eta = 1 at most 1/4 / sqrt(2) = 0.1768 (the first bound,
    # s (|n_x| + |n_y|) / 4, is 0.3536).
    r = 1 / np.sqrt(2.0)
    np.testing.assert_allclose(ramp_error(-r, 0.0, 0.0, r), 0.25 * r)
    # The line clips the corner (1, 1): phi = (xi + eta - 1.8) / sqrt(2), the interpolant
    # 0.2 r xi eta. On the edges it crosses at 0.8: |f_a| |f_b| / (|f_a| + |f_b|) = 0.16 r; along
    # the line, 0.2 r xi (1.8 - xi) peaks inside, at xi = 0.9: 0.2 r 0.81 = 0.162 r.
    np.testing.assert_allclose(ramp_error(-1.8 * r, -0.8 * r, -0.8 * r, 0.2 * r), 0.162 * r)
    # No crossing: zero.
    assert ramp_error(1.0, 2.0, 3.0, 4.0) == 0.0 and ramp_error(-1.0, -2.0, -3.0, -4.0) == 0.0


def test_smooth_factor_of_a_twisted_cell():
    # One 10 x 10 cell, P11 moved right by 2: Ea = (10, 0), Eb = (0, 10), T = (2, 0).
    # DF at the centre: columns (1.1, 0) and (0.1, 1); |DF|_F^2 = 2.22, det = 1.1:
    # sigma_min = (sqrt(4.42) - sqrt(0.02)) / 2 = 0.980480; minus |T|/2 sqrt(2)/10 = 0.141421:
    # sigma >= 0.839059, |DG| <= 1.191813; smooth = |DG|^3 |T| / (4 * 10 * 10) = 0.0084645.
    mesh = np.array([[[0.0, 0.0], [10.0, 0.0]], [[0.0, 10.0], [12.0, 10.0]]])
    t = cell_tables(mesh, 10, 10)
    np.testing.assert_allclose(t.smooth, [[0.0084645]], rtol=1e-4)
    np.testing.assert_allclose(t.newton, [1.191813 * 2.0], rtol=1e-5)
    assert t.kink_v.shape == (1, 2) and not t.kink_v.any()  # border lines are not kinks
    assert t.kink_h.shape == (2, 1) and not t.kink_h.any()


def test_kink_factor_of_a_bent_grid_line():
    # Two 10 x 10 cells side by side; the right column moved right by 2: the line u = 1 bends.
    # d2x = P[r, 2] - 2 P[r, 1] + P[r, 0] = (2, 0) on both rows: |jump DF| = 2 / 10 = 0.2.
    # The line's image (10, 0) -> (10, 10) has normal (1, 0): (|n_x| + |n_y|) / 4 = 0.25.
    # Left cell DF = I, right cell DF = diag(1.2, 1), both untwisted: |DG| <= 1.
    # kink_v = 0.25 * 0.2 * 1 * 1 = 0.05.
    mesh = uniform_grid(10, 20, 2, 3)
    mesh[:, 2, 0] += 2.0
    t = cell_tables(mesh, 10, 20)
    np.testing.assert_allclose(t.kink_v, [[0.0, 0.05, 0.0]], atol=1e-12)
    np.testing.assert_allclose(t.smooth, 0.0, atol=1e-15)


def test_node_cell_bound_counts_only_crossed_lines():
    mesh = uniform_grid(10, 20, 2, 3)
    mesh[:, 2, 0] += 2.0
    t = cell_tables(mesh, 10, 20)
    # Node cells of side 4 px; corners in grid units (u = x / 10 left of the line).
    straddle_u = (np.array([0.8]), np.array([1.1]), np.array([0.8]), np.array([1.1]))
    left_u = (np.array([0.3]), np.array([0.7]), np.array([0.3]), np.array([0.7]))
    v = (np.array([0.2]), np.array([0.2]), np.array([0.6]), np.array([0.6]))
    np.testing.assert_allclose(node_cell_bound(t, straddle_u, v, 4.0), [4.0 * 0.05])
    np.testing.assert_allclose(node_cell_bound(t, left_u, v, 4.0), [0.0], atol=1e-15)
    # Past the last line the border cell's polynomial extends: no kink at u = 2.
    past = (np.array([1.5]), np.array([2.5]), np.array([1.5]), np.array([2.5]))
    np.testing.assert_allclose(node_cell_bound(t, past, v, 4.0), [0.0], atol=1e-15)
    # Corners spread over three cells: no bound (refined exactly).
    t3 = cell_tables(uniform_grid(10, 30, 2, 4), 10, 30)
    wide_u = (np.array([0.5]), np.array([2.5]), np.array([0.5]), np.array([2.5]))
    assert node_cell_bound(t3, wide_u, v, 4.0)[0] == np.inf


def kinked_mesh(height: int, width: int, rows: int, cols: int, seed: int = 0) -> np.ndarray:
    """A smooth barrel warp plus random vertex jitter (0.3 px) and one column bent by 1.5 px:
    grid lines with kinks of the size a solver's line and face terms leave."""
    g = uniform_grid(height, width, rows, cols)
    c = np.array([width / 2, height / 2])
    d = (g - c) / max(width, height)
    m = g + 0.08 * max(width, height) * d * np.sum(d * d, axis=-1, keepdims=True)
    m = m + np.random.default_rng(seed).normal(0.0, 0.3, m.shape)
    m[:, cols // 3, 0] += 1.5
    return m


def test_bound_holds_on_a_kinked_mesh():
    H, W, rows, cols = 96, 128, 9, 13  # cells ~10.7 x 12 px
    mesh = kinked_mesh(H, W, rows, cols)
    gx, gy = W / (cols - 1), H / (rows - 1)
    exact = invert_points(mesh, H, W, np.stack(np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5), -1),
                          tol=1e-9)
    t = cell_tables(mesh, H, W)
    for s in (4, 8):
        nx, ny = W // s, H // s
        nodes = invert_points(mesh, H, W, np.stack(np.meshgrid(np.arange(nx + 1) * s,
                                                               np.arange(ny + 1) * s), -1), tol=1e-9)
        big = cv2.resize(nodes.astype(np.float32), ((nx + 1) * s, (ny + 1) * s),
                         interpolation=cv2.INTER_LINEAR)
        err = np.linalg.norm(big[s // 2 : s // 2 + H, s // 2 : s // 2 + W] - exact, axis=-1)
        per_cell = err.reshape(ny, s, nx, s).max(axis=(1, 3))
        bound = node_cell_bound(t, grid_corners(nodes[..., 0] / gx), grid_corners(nodes[..., 1] / gy), s)
        assert per_cell.max() > 0.05  # the kinks matter at this step
        assert np.all(per_cell <= bound + 2e-4)  # 2e-4: float32 tables
