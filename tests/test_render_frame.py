"""render_frame / inverse_maps: identity, dot positions, accuracy of the inverse, border."""

import numpy as np

from jaxwarp.projection import focal_from_fov, stereographic_mesh, uniform_grid
from jaxwarp.render import inverse_maps, render_frame, warp_points

H, W = 240, 320


def smooth_mesh(
    height: int,
    width: int,
    rows: int = 25,
    cols: int = 33,
    *,
    blend: float = 0.7,
    fov: float = 110.0,
    bump: tuple[float, float] = (0.15, -0.1),
) -> np.ndarray:
    """The stereographic mesh blended toward the grid by `blend`, plus a Gaussian bump.

    m = g + blend (m_stereo - g) + exp(-|g - c|^2 / (2 sigma^2)) sigma (bx, by),
    c = (0.7 W, 0.35 H), sigma = 0.08 W.
    """
    g = uniform_grid(height, width, rows, cols)
    m = g + blend * (stereographic_mesh(g, height, width, focal_from_fov(fov, height, width)) - g)
    c = np.array([0.7 * width, 0.35 * height])
    sigma = 0.08 * width
    w = np.exp(-np.sum((g - c) ** 2, axis=-1) / (2 * sigma**2))
    return m + w[..., None] * (sigma * np.asarray(bump))


def _pixel_centres(height: int, width: int) -> np.ndarray:
    return np.stack(np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5), axis=-1)


def test_identity_mesh_returns_input():
    frame = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    out = render_frame(frame, uniform_grid(H, W, 13, 17))
    assert out.dtype == np.uint8 and out.shape == frame.shape
    np.testing.assert_array_equal(out, frame)


def test_identity_maps_are_pixel_indices():
    map_x, map_y = inverse_maps(uniform_grid(H, W, 9, 9), H, W)
    assert map_x.dtype == np.float32 and map_x.shape == (H, W)
    np.testing.assert_allclose(map_x, np.broadcast_to(np.arange(W), (H, W)), atol=1e-3)
    np.testing.assert_allclose(map_y, np.broadcast_to(np.arange(H)[:, None], (H, W)), atol=1e-3)


def test_inverse_maps_accuracy_on_smooth_mesh():
    mesh = smooth_mesh(H, W)
    map_x, map_y = inverse_maps(mesh, H, W)
    src = np.stack([map_x + 0.5, map_y + 0.5], axis=-1).astype(np.float64)
    err = np.linalg.norm(warp_points(mesh, H, W, src) - _pixel_centres(H, W), axis=-1)
    assert np.percentile(err, 99) < 0.05
    assert err.max() < 0.15


def test_inverse_maps_exact_for_affine_mesh():
    a = np.array([[0.9, 0.1], [-0.05, 1.05]])
    mesh = uniform_grid(H, W, 7, 9) @ a.T + np.array([5.0, -3.0])
    map_x, map_y = inverse_maps(mesh, H, W)
    src = np.stack([map_x + 0.5, map_y + 0.5], axis=-1).astype(np.float64)
    err = np.linalg.norm(warp_points(mesh, H, W, src) - _pixel_centres(H, W), axis=-1)
    assert err.max() < 2e-3  # float32 tables; edge strips extrapolated linearly


def test_dots_land_where_warp_points_predicts():
    sigma = 1.2
    xs, ys = np.meshgrid(np.linspace(20, W - 20, 9), np.linspace(20, H - 20, 7))
    dots = np.stack([xs, ys], axis=-1).reshape(-1, 2) + 0.37  # off the pixel lattice
    c = _pixel_centres(H, W)
    img = np.zeros((H, W))
    for d in dots:
        img += np.exp(-np.sum((c - d) ** 2, axis=-1) / (2 * sigma**2))
    frame = np.repeat(np.clip(255 * img, 0, 255).astype(np.uint8)[..., None], 3, axis=-1)
    mesh = smooth_mesh(H, W)
    out = render_frame(frame, mesh)[..., 1].astype(np.float64)
    pred = warp_points(mesh, H, W, dots)
    assert np.max(np.linalg.norm(pred - dots, axis=-1)) > 10  # the mesh moves dots a lot
    for p in pred:
        j0, i0 = int(p[0]), int(p[1])
        win = out[i0 - 6 : i0 + 7, j0 - 6 : j0 + 7]
        wc = c[i0 - 6 : i0 + 7, j0 - 6 : j0 + 7]
        centroid = np.sum(wc * win[..., None], axis=(0, 1)) / win.sum()
        assert np.linalg.norm(centroid - p) < 0.5, (p, centroid)


def test_no_black_edges_when_border_pulled_in():
    # Border vertices pulled 3 px inward: outputs near the edge sample a hair outside the frame.
    frame = np.random.default_rng(1).integers(60, 256, (H, W, 3), dtype=np.uint8)
    g = uniform_grid(H, W, 9, 11)
    centre = np.array([W / 2, H / 2])
    mesh = centre + (g - centre) * np.array([1 - 6 / W, 1 - 6 / H])
    out = render_frame(frame, mesh)
    assert out.shape == frame.shape
    assert out.min() >= 60
