"""Renderer: reuse over a sequence, buffers, mesh changes, and bad input named in the error."""

import math

import numpy as np
import pytest

from jaxwarp.projection import uniform_grid
from jaxwarp.render import Renderer, render_frame

H, W = 60, 80


def wavy(rows: int, cols: int, phase: float) -> np.ndarray:
    g = uniform_grid(H, W, rows, cols)
    return g + np.stack([2.0 * np.sin(g[..., 1] / 9 + phase), 1.5 * np.cos(g[..., 0] / 11 + phase)], -1)


def test_reuse_gives_the_tables_of_a_fresh_renderer():
    r = Renderer(H, W)
    for phase in (0.0, 0.4, 0.8, 0.8):
        mesh = wavy(7, 9, phase)
        reused = r.inverse(mesh).copy()
        fresh = Renderer(H, W).inverse(mesh)
        # Both are within Newton's tolerance (1e-3 px) of the exact inverse wherever refined, and the
        # same interpolant elsewhere.
        assert np.abs(reused - fresh).max() < 3e-3
        assert r.stats.bound_px <= 0.05


def test_mesh_shape_may_change_between_calls():
    r = Renderer(H, W)
    frame = np.random.default_rng(0).integers(0, 256, (H, W), dtype=np.uint8)
    a = r.render(frame, wavy(7, 9, 0.0))
    b = r.render(frame, wavy(5, 6, 0.0))
    c = r.render(frame, wavy(7, 9, 0.0))
    assert a.shape == b.shape == c.shape == (H, W)
    assert np.abs(a.astype(int) - c.astype(int)).max() <= 1  # tables equal to Newton's tolerance


def test_identity_mesh_and_output_buffer():
    frame = np.random.default_rng(1).integers(0, 256, (H, W, 3), dtype=np.uint8)
    out = np.empty_like(frame)
    r = Renderer(H, W)
    res = r.render(frame, uniform_grid(H, W, 5, 6), out=out)
    assert res is out
    np.testing.assert_array_equal(out, frame)
    assert r.stats.refined_pixels == 0 and r.stats.levels == 1


def test_unbounded_reports_no_bound():
    r = Renderer(H, W, tol_px=None)
    r.maps(wavy(7, 9, 0.0))
    assert r.stats.bound_px == math.inf and r.stats.refined_pixels == 0


@pytest.mark.parametrize("tol", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_tolerance_is_named(tol):
    with pytest.raises(ValueError, match="tol_px"):
        Renderer(H, W, tol_px=tol)


def test_tolerance_below_rounding_asks_for_float_tables():
    with pytest.raises(ValueError, match="fixed_point=False"):
        Renderer(H, W, tol_px=0.02, fixed_point=True)
    Renderer(H, W, tol_px=0.02)  # float tables (the default) have no 1/32 px rounding


def test_table_kinds():
    mesh = wavy(7, 9, 0.0)
    m1, m2 = Renderer(H, W).maps(mesh)
    assert m1.dtype == np.float32 and m1.shape == (H, W, 2) and m2 is None
    m1, m2 = Renderer(H, W, tol_px=None, fixed_point=True).maps(mesh)
    assert m1.dtype == np.int16 and m1.shape == (H, W, 2) and m2.dtype == np.uint16


@pytest.mark.parametrize("kw", [{"step": 3}, {"step": 0}, {"coarse_step": 5},
                                {"step": 4, "coarse_step": 12}])
def test_bad_steps_are_named(kw):
    with pytest.raises(ValueError, match="step"):
        Renderer(H, W, **kw)


def test_bad_frame_and_size_are_named():
    r = Renderer(H, W)
    with pytest.raises(ValueError, match=r"\(60, 80\)"):
        r.render(np.zeros((W, H, 3), np.uint8), uniform_grid(H, W, 5, 6))
    with pytest.raises(ValueError, match="frame size"):
        Renderer(0, 10)
    with pytest.raises(ValueError, match="frame must be"):
        render_frame(np.zeros(5, np.uint8), uniform_grid(H, W, 5, 6))


def test_bad_mesh_is_named():
    r = Renderer(H, W)
    with pytest.raises(ValueError, match="mesh"):
        r.maps(np.zeros((1, 4, 2)))
    bad = uniform_grid(H, W, 5, 6)
    bad[2, 3, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        r.maps(bad)
