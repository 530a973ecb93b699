"""The line taper near faces: region moments, the taper itself and the line rows it weighs.

Tiny mesh: 16 x 12 px, 5 x 4 vertices, cells of 4 x 4 px. A box (6, 2)-(10, 6) doubled is
x in [4, 12], y in [0, 8]; with binary membership (region_softness 0, no mask) its region is the
9 vertices x in {4, 8, 12}, y in {0, 4, 8}.
"""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import (frame_data, line_piece_weights, line_taper, region_moments,
                            rows_bucket, stack_block)
from jaxwarp.projection import uniform_grid

H, W = 12, 16
BOX = (0, 6.0, 2.0, 10.0, 6.0)
# the region's ellipse: variance (16 + 0 + 16) / 3 per axis plus the cell's own 4^2 / 12
VAR = 32.0 / 3.0 + 16.0 / 12.0  # = 12
RADIUS = np.sqrt(4 * VAR)  # d = 1 on the region's edge: sqrt(48) px from the centre


def _cfg(**kw):
    return make_config("paper", height=H, width=W, rows=4, cols=5, **kw)


def test_region_moments_by_hand():
    cfg = _cfg()
    fd = frame_data(cfg, 20.0, [BOX])
    assert fd.face_member.sum() == 9.0
    centre, cov, mass = region_moments(fd.face_member, uniform_grid(H, W, 4, 5), cfg.cell)
    np.testing.assert_allclose(centre, [[8.0, 4.0]])
    np.testing.assert_allclose(cov, [[[VAR, 0.0], [0.0, VAR]]])
    np.testing.assert_allclose(mass, [9.0])


def test_taper_values_by_hand():
    centre, cov = np.array([[8.0, 4.0]]), np.array([np.eye(2) * VAR])
    # pieces at d = 0.5, 1.25, 1.5, 2 and 3 region radii to the right of the centre
    d = np.array([0.5, 1.25, 1.5, 2.0, 3.0])
    mid = np.stack([8.0 + d * RADIUS, np.full(5, 4.0)], axis=1)
    # inner 1, outer 2: t = d - 1 clipped, s(t) = 3 t^2 - 2 t^3: 0, 3/16 - 2/64, 1/2, 1, 1
    np.testing.assert_allclose(line_taper(mid, centre, cov, 1.0, 2.0),
                               [0.0, 0.15625, 0.5, 1.0, 1.0], atol=1e-12)
    # the hard cut (outer <= inner) and no taper
    np.testing.assert_array_equal(line_taper(mid, centre, cov, 1.5, 1.5), [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(line_taper(mid, centre, cov, 0.0, 0.0), np.ones(5))


def test_taper_of_two_faces_multiplies():
    cov = np.array([np.eye(2) * VAR] * 2)
    centres = np.array([[0.0, 0.0], [3.0 * RADIUS, 0.0]])
    mid = np.array([[1.5 * RADIUS, 0.0]])  # 1.5 radii from both: 1/2 x 1/2
    np.testing.assert_allclose(line_taper(mid, centres, cov, 1.0, 2.0), [0.25])


def test_taper_follows_the_region_ellipse():
    # an elongated region: 4 Sigma = diag(4, 64) -> semi-axes 2 and 8 px
    cov = np.array([np.diag([1.0, 16.0])])
    mid = np.array([[3.0, 0.0], [0.0, 12.0]])  # both at d = 1.5
    np.testing.assert_allclose(line_taper(mid, np.zeros((1, 2)), cov, 1.0, 2.0), [0.5, 0.5])


def test_piece_weights_and_line_rows():
    # a horizontal line at y = 4 from x = 0 to 16 crosses the 4 quads of row 0 (lengths 4 each);
    # its midpoints (2, 4), (6, 4), (10, 4), (14, 4) lie 6, 2, 2, 6 px from the region's centre
    cfg = _cfg(line_taper_inner=0.25, line_taper_outer=1.0)
    fd = frame_data(cfg, 20.0, [BOX], None, np.array([[0.0, 4.0, 16.0, 4.0]]))
    np.testing.assert_allclose(fd.line_mid, [[2, 4], [6, 4], [10, 4], [14, 4]])
    d = np.array([6.0, 2.0, 2.0, 6.0]) / RADIUS
    t = np.clip((d - 0.25) / 0.75, 0, 1)
    want = 64.0 * t * t * (3 - 2 * t)  # lambda_l = 64 (paper)
    w = line_piece_weights(fd, cfg, uniform_grid(H, W, 4, 5))
    np.testing.assert_allclose(w, want, rtol=1e-12)
    assert 0 < w[1] < w[0] < 64.0
    # stack_block's line rows are sqrt(w) (k kron n): the Gram matrices carry w
    block = stack_block(cfg, [fd], [{0: 0}], 1, 2, rows_bucket([fd]))
    g = (fd.line_coef[:, :, None] * fd.line_normal[:, None, :]).reshape(-1, 8)
    for j, (r, c) in enumerate(fd.line_quad):
        got = np.asarray(block.line_rows, np.float64)[0, r, c, 0]
        np.testing.assert_allclose(got, np.sqrt(want[j]) * g[j], rtol=1e-5, atol=1e-6)


def test_no_faces_or_no_taper_keeps_the_line_weight():
    cfg = _cfg(line_taper_inner=1.0, line_taper_outer=2.0)
    segs = np.array([[0.0, 4.0, 16.0, 4.0]])
    grid = uniform_grid(H, W, 4, 5)
    np.testing.assert_array_equal(line_piece_weights(frame_data(cfg, 20.0, [], None, segs), cfg,
                                                     grid), 64.0)
    plain = _cfg()
    np.testing.assert_array_equal(
        line_piece_weights(frame_data(plain, 20.0, [BOX], None, segs), plain, grid), 64.0)


def test_taper_needs_midpoints():
    import dataclasses

    cfg = _cfg(line_taper_inner=1.0, line_taper_outer=2.0)
    fd = frame_data(cfg, 20.0, [BOX], None, np.array([[0.0, 4.0, 16.0, 4.0]]))
    with pytest.raises(ValueError, match="midpoint"):
        line_piece_weights(dataclasses.replace(fd, line_mid=None), cfg, uniform_grid(H, W, 4, 5))


def test_bad_taper_is_refused():
    with pytest.raises(ValueError, match="line_taper"):
        _cfg(line_taper_inner=-1.0)
    with pytest.raises(ValueError, match="line_taper"):
        _cfg(line_taper_outer=float("nan"))
