"""Global projections: inverses, centre scale, straightness/conformality, crop and pad fits."""

import math

import numpy as np
import pytest

from jaxwarp import baselines as B
from jaxwarp.projection import focal_from_fov

H, W = 120, 160
F = focal_from_fov(105, H, W)


def _proj(m, **kw):
    return B.get_projection(m, height=H, width=W, focal=F, **kw)


def _rays(n=500, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform([0, 0], [W, H], (n, 2))
    return (p[:, 0] - W / 2) / F, (p[:, 1] - H / 2) / F


@pytest.mark.parametrize("method", B.GLOBAL_METHODS)
def test_inverse_undoes_forward(method):
    pr = _proj(method)
    x, y = _rays()
    u, v = pr.forward(x, y)
    xx, yy = pr.inverse(u, v)
    assert np.allclose(xx, x, atol=1e-9) and np.allclose(yy, y, atol=1e-9)


@pytest.mark.parametrize("method", ["perspective", "stereographic", "mercator", "pannini"])
def test_unit_scale_at_the_optical_centre(method):
    pr = _proj(method)
    e = 1e-6
    u, v = pr.forward(np.array([e, 0.0]), np.array([0.0, e]))
    assert u[0] / e == pytest.approx(1.0, abs=1e-6) and v[1] / e == pytest.approx(1.0, abs=1e-6)


def _jacobian(pr, x, y, e=1e-6):
    ux, vx = pr.forward(x + e, y)
    um, vm = pr.forward(x - e, y)
    uy, vy = pr.forward(x, y + e)
    un, vn = pr.forward(x, y - e)
    return np.stack([[(ux - um), (uy - un)], [(vx - vm), (vy - vn)]]) / (2 * e)


@pytest.mark.parametrize("method", ["stereographic", "mercator"])
def test_conformal_projections_preserve_angles_on_the_sphere(method):
    pr = _proj(method)
    rng = np.random.default_rng(3)
    lon, lat = rng.uniform(-0.8, 0.8, 40), rng.uniform(-0.6, 0.6, 40)

    def q(lo, la):  # ray at longitude lo, latitude la -> plane
        x = np.tan(lo)
        y = np.tan(la) / np.cos(lo)
        return np.stack(pr.forward(x, y))

    e = 1e-6
    d_lon = (q(lon + e, lat) - q(lon - e, lat)) / (2 * e) / np.cos(lat)  # unit east
    d_lat = (q(lon, lat + e) - q(lon, lat - e)) / (2 * e)                # unit north
    assert np.allclose(np.hypot(*d_lon), np.hypot(*d_lat), rtol=1e-5)
    assert np.allclose(np.sum(d_lon * d_lat, axis=0), 0, atol=1e-5)


@pytest.mark.parametrize("method", ["pannini", "mercator"])
def test_vertical_lines_stay_vertical(method):
    pr = _proj(method)
    x = np.full(20, 0.7)
    y = np.linspace(-0.8, 0.8, 20)
    u, _ = pr.forward(x, y)
    assert np.ptp(u) < 1e-12


def test_pannini_d0_is_perspective_and_d1_is_the_classic():
    x, y = _rays()
    u, v = _proj("pannini", pannini_d=0.0).forward(x, y)
    assert np.allclose(u, x) and np.allclose(v, y)
    # d = 1: horizontal coordinate 2 tan(lon/2) (the stereographic cylinder).
    u, v = _proj("pannini", pannini_d=1.0).forward(x, y)
    assert np.allclose(u, 2 * np.tan(np.arctan(x) / 2))
    # The horizon (y = 0) stays straight and the centre column is unchanged.
    assert np.allclose(_proj("pannini").forward(x, 0 * y)[1], 0)
    assert np.allclose(_proj("pannini").forward(0 * x, y)[1], y)


def test_zorin_barr_blends_perspective_and_stereographic():
    x, y = _rays()
    u, v = _proj("zorin-barr", zorin_barr_lambda=1.0).forward(x, y)
    assert np.allclose(u, x) and np.allclose(v, y)
    u0, v0 = _proj("zorin-barr", zorin_barr_lambda=0.0).forward(x, y)
    us, vs = _proj("stereographic").forward(x, y)
    ratio = u0 / us
    assert np.allclose(ratio, ratio[0]) and np.allclose(v0 / vs, ratio[0])  # a scaled stereo
    # The frame corner (half-diagonal R) is fixed for every lambda.
    R = 0.5 * math.hypot(W, H) / F
    c = R / math.sqrt(2)
    for lam in (0.0, 0.3, 1.0):
        u, v = _proj("zorin-barr", zorin_barr_lambda=lam).forward(np.array([c]), np.array([c]))
        assert math.hypot(u[0], v[0]) == pytest.approx(R)
    with pytest.raises(ValueError):
        _proj("zorin-barr", zorin_barr_lambda=1.5)


@pytest.mark.parametrize("method", B.GLOBAL_METHODS)
def test_crop_fills_the_frame_and_pad_shows_the_whole_image(method):
    mx, my = B.inverse_map(method, H, W, F, fit="crop")
    # Every output pixel takes a source pixel inside the frame (remap index coordinates).
    assert mx.min() >= -0.5 - 1e-3 and mx.max() <= W - 0.5 + 1e-3
    assert my.min() >= -0.5 - 1e-3 and my.max() <= H - 0.5 + 1e-3
    border = np.concatenate([np.stack([np.linspace(0, W, 50), np.zeros(50)], -1),
                             np.stack([np.linspace(0, W, 50), np.full(50, H)], -1),
                             np.stack([np.zeros(50), np.linspace(0, H, 50)], -1),
                             np.stack([np.full(50, W), np.linspace(0, H, 50)], -1)])
    q = B.forward_points(method, border, H, W, F, fit="pad")
    assert q[:, 0].min() >= -1e-6 and q[:, 0].max() <= W + 1e-6
    assert q[:, 1].min() >= -1e-6 and q[:, 1].max() <= H + 1e-6
    # ... and touches the frame on at least one axis.
    assert min(q[:, 0].min(), q[:, 1].min()) < 0.05


@pytest.mark.parametrize("method", B.GLOBAL_METHODS)
@pytest.mark.parametrize("fit", ["crop", "pad"])
def test_inverse_map_inverts_the_forward_mapping(method, fit):
    mx, my = B.inverse_map(method, H, W, F, fit=fit, dtype=np.float64)
    ii, jj = np.mgrid[0:H:7, 0:W:9]
    ok = mx[ii, jj] > -1  # pixels with a source
    src = np.stack([mx[ii, jj] + 0.5, my[ii, jj] + 0.5], -1)[ok]
    out = B.forward_points(method, src, H, W, F, fit=fit)
    assert np.allclose(out, np.stack([jj + 0.5, ii + 0.5], -1)[ok], atol=1e-6)
    assert ok.mean() > 0.7


def test_global_warp_warps_frames_and_blends_with_strength():
    frame = np.zeros((H, W, 3), np.uint8)
    frame[::10] = 255
    gw = B.GlobalWarp("stereographic", H, W)
    out = gw(frame, F)
    assert out.shape == frame.shape and not np.array_equal(out, frame)
    assert np.array_equal(B.GlobalWarp("stereographic", H, W, strength=0.0)(frame, F), frame)
    half = B.GlobalWarp("stereographic", H, W, strength=0.5).mesh(F, 5, 5)
    full = gw.mesh(F, 5, 5)
    from jaxwarp.projection import uniform_grid

    g = uniform_grid(H, W, 5, 5)
    assert np.allclose(half, g + 0.5 * (full - g))
    assert np.array_equal(B.GlobalWarp("perspective", H, W)(frame, F), frame)


def test_unknown_method_is_rejected():
    with pytest.raises(ValueError, match="unknown projection"):
        B.get_projection("fisheye")
