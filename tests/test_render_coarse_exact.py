"""The coarse-grid render against the exact inverse: the tables within the bound at every pixel
centre, and the rendered image against the exact-inverse render."""

import cv2
import numpy as np
import pytest

from jaxwarp.projection import uniform_grid
from jaxwarp.render import QUANTISATION_PX, Renderer, inverse_maps, invert_points, render_frame

H, W, ROWS, COLS = 120, 160, 13, 17  # cells of 10 x 10 px, the default mesh's density at 640 x 480


def kinked_mesh(seed: int = 1) -> np.ndarray:
    """A smooth barrel warp plus random vertex jitter (0.3 px) and one column bent by 1.5 px: grid
    lines with kinks of the size the solver's line and face terms leave (interpolating the inverse
    without refinement errs by ~0.3 px here)."""
    g = uniform_grid(H, W, ROWS, COLS)
    c = np.array([W / 2, H / 2])
    d = (g - c) / W
    m = g + 0.08 * W * d * np.sum(d * d, axis=-1, keepdims=True)
    m = m + np.random.default_rng(seed).normal(0.0, 0.3, m.shape)
    m[:, COLS // 3, 0] += 1.5
    return m


def exact_inverse(mesh: np.ndarray) -> np.ndarray:
    """F^-1 at every pixel centre by Newton to 1e-9 cells, (H, W, 2) continuous coordinates."""
    centres = np.stack(np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5), axis=-1)
    return invert_points(mesh, H, W, centres, tol=1e-9)


def decode_fixed(map1: np.ndarray, map2: np.ndarray) -> np.ndarray:
    """The source positions (pixel-centre convention) a CV_16SC2 + CV_16UC1 pair stands for."""
    return np.stack([map1[..., 0] + (map2 & 31) / 32.0, map1[..., 1] + (map2 >> 5) / 32.0], axis=-1)


def test_fixed_point_tables_within_the_bound():
    mesh = kinked_mesh()
    exact = exact_inverse(mesh)
    r = Renderer(H, W, tol_px=0.05, fixed_point=True)
    map1, map2 = r.maps(mesh)
    err = np.linalg.norm(decode_fixed(map1, map2) + 0.5 - exact, axis=-1)
    assert r.stats.refined_pixels > 0 and r.stats.levels == 2  # the kinks needed refinement
    assert r.stats.bound_px <= 0.05
    assert err.max() <= r.stats.bound_px
    # Without refinement the same node grid errs far beyond the bound: the test can fail.
    plain = Renderer(H, W, tol_px=None, fixed_point=False, step=4).inverse(mesh)
    assert np.linalg.norm(plain + 0.5 - exact, axis=-1).max() > 0.2


def test_float_tables_within_the_bound_and_rounding_is_the_difference():
    mesh = kinked_mesh(seed=2)
    exact = exact_inverse(mesh)
    r = Renderer(H, W, tol_px=0.05, fixed_point=False)
    table, none = r.maps(mesh)
    assert none is None and table.dtype == np.float32 and table.shape == (H, W, 2)
    err = np.linalg.norm(table + 0.5 - exact, axis=-1)
    assert err.max() <= r.stats.bound_px <= 0.05
    # The fixed-point pair is the float table rounded to 1/32 px: at most sqrt(2)/64 apart (the
    # second call starts Newton from the first: the two tables agree to Newton's tolerance).
    f = Renderer(H, W, tol_px=0.05, fixed_point=True)
    fixed = decode_fixed(*f.maps(mesh))
    rounding = np.linalg.norm(fixed - f.inverse(mesh), axis=-1)
    assert 0.01 < rounding.max() <= QUANTISATION_PX + 2e-3


def test_inverse_maps_within_tolerance():
    mesh = kinked_mesh(seed=3)
    exact = exact_inverse(mesh)
    map_x, map_y = inverse_maps(mesh, H, W)
    assert map_x.dtype == np.float32 and map_x.flags["C_CONTIGUOUS"]
    err = np.hypot(map_x + 0.5 - exact[..., 0], map_y + 0.5 - exact[..., 1])
    assert err.max() <= 0.05
    loose_x, loose_y = inverse_maps(mesh, H, W, tol_px=0.2)
    loose = np.hypot(loose_x + 0.5 - exact[..., 0], loose_y + 0.5 - exact[..., 1])
    assert err.max() < loose.max() <= 0.2


@pytest.mark.parametrize("fixed, mean_max, peak_max", [(True, 0.2, 2.0), (False, 0.02, 1.0)])
def test_rendered_image_matches_exact_inverse_render(fixed, mean_max, peak_max):
    rng = np.random.default_rng(0)
    frame = cv2.GaussianBlur(rng.integers(0, 256, (H, W, 3), dtype=np.uint8), (0, 0), 1.5)
    frame = cv2.normalize(frame, None, 0, 255, cv2.NORM_MINMAX)
    mesh = kinked_mesh()
    exact = exact_inverse(mesh).astype(np.float32) - 0.5
    reference = cv2.remap(frame, exact[..., 0], exact[..., 1], cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    out = Renderer(H, W, fixed_point=fixed).render(frame, mesh)
    assert out.shape == frame.shape and out.dtype == np.uint8
    diff = np.abs(out.astype(np.float64) - reference)
    assert diff.mean() < mean_max and diff.max() <= peak_max
    # The unrefined interpolant differs visibly at the kinks.
    plain = render_frame(frame, mesh, tol_px=None, step=4).astype(np.float64)
    assert np.abs(plain - reference).max() > 2 * peak_max
