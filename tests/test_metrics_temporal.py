"""wobble and border_error."""

import numpy as np

from jaxwarp.metrics import border_error, wobble
from jaxwarp.projection import uniform_grid

H, W = 60, 80


def test_constant_acceleration_wobble():
    # x(t) = x0 + v t + a t^2 / 2: the second difference is a for every vertex and frame.
    g = uniform_grid(H, W, 4, 5)
    t = np.arange(7, dtype=float)[:, None, None, None]
    a, v = np.array([0.3, -0.4]), np.array([1.0, 2.0])
    meshes = g + v * t + 0.5 * a * t**2
    out = wobble(meshes)
    np.testing.assert_allclose(out["p99"], 0.5)
    np.testing.assert_allclose(out["max"], 0.5)
    assert out["per_frame"].shape == (5,)


def test_constant_velocity_has_no_wobble():
    g = uniform_grid(H, W, 3, 3)
    meshes = np.stack([g + 1.5 * k for k in range(5)])
    assert wobble(meshes)["max"] < 1e-12


def test_one_jittering_vertex():
    # One vertex of 20 jumps by d at frame 2: second differences d, -2d, d at t = 1, 2, 3.
    g = uniform_grid(H, W, 4, 5)
    meshes = np.repeat(g[None], 5, axis=0)
    meshes[2, 1, 1] += [3.0, 4.0]
    out = wobble(meshes)
    np.testing.assert_allclose(out["max"], 10.0)
    np.testing.assert_allclose(out["per_frame"], [5.0, 10.0, 5.0])


def test_border_of_shifted_mesh():
    g = uniform_grid(H, W, 4, 5)
    out = border_error(np.stack([g, g + [2.0, 0.0], g + [0.0, -1.5]]), H, W)
    np.testing.assert_allclose(out["per_frame"], [0.0, 2.0, 1.5])
    np.testing.assert_allclose(out["max"], 2.0)


def test_border_ignores_interior_and_sliding():
    g = uniform_grid(H, W, 4, 5)
    m = g.copy()
    m[1:-1, 1:-1] += 7.0  # interior vertices
    m[0, 1:-1, 0] += 3.0  # top-row vertices sliding along the top border
    assert border_error(m, H, W)["max"] == 0.0
