"""beside_line_bend: the bend of the parts of lines 1.25 to 2 head radii from the nearest head,
and how it splits the lines with the far-line bend."""

import numpy as np

from jaxwarp.metrics import BESIDE_BAND, beside_line_bend, line_bend
from jaxwarp.projection import uniform_grid

H, W = 120, 200
HEAD = np.array([[[100.0, 60.0]]])  # one head of radius 10 at the centre
RAD = np.array([[10.0]])


def _bump_mesh(sag, cols=51):
    """y += sag exp(-((x - 100) / 15)^2): lines through the middle bow near the head only."""
    g = uniform_grid(H, W, 31, cols)
    return (g + np.stack([np.zeros(g.shape[:2]), sag * np.exp(-((g[..., 0] - 100) / 15) ** 2)],
                         -1))[None]


def _hline(y, n=2001):
    return np.stack([np.linspace(0, W, n), np.full(n, y)], axis=-1)


def test_band_is_1_25_to_2_radii():
    assert BESIDE_BAND == (1.25, 2.0)


def test_line_tangent_to_the_band():
    # y = 75 passes 15 px = 1.5 radii below the head: its samples with distance 12.5 .. 20 px form
    # one run, x in 100 +- sqrt(20^2 - 15^2) = +- 13.2 px (the inner circle is never reached)
    mesh = _bump_mesh(2.0)
    out = beside_line_bend(mesh, H, W, [[_hline(75.0)]], HEAD, RAD)
    assert out["count"] == 1
    far = line_bend(mesh, H, W, [[_hline(75.0)]], HEAD, RAD)
    assert far["count"] == 2  # the parts beyond 2 radii, either side
    # the warped run: y = 75 + 2 exp(-((x-100)/15)^2) over |x - 100| <= 13.2 (the mesh is linear
    # between vertices 4 px apart); its TLS line is horizontal by symmetry, the largest distance
    # is at the middle or the ends: max |f - mean f|
    x = np.linspace(100 - np.sqrt(175.0), 100 + np.sqrt(175.0), 2001)
    g = uniform_grid(H, W, 31, 51)[0, :, 0]
    f = np.interp(x, g, 2.0 * np.exp(-((g - 100) / 15) ** 2))
    np.testing.assert_allclose(out["max"], np.max(np.abs(f - f.mean())), rtol=0.02)


def test_lines_through_or_far_from_the_head():
    mesh = _bump_mesh(2.0)
    # y = 60 runs through the head: two short runs in the band (x in [80, 87.5] and its mirror,
    # 7.5 px long) are shorter than the 10 px minimum; with a 5 px minimum they count
    through = beside_line_bend(mesh, H, W, [[_hline(60.0)]], HEAD, RAD)
    assert through["count"] == 0
    assert beside_line_bend(mesh, H, W, [[_hline(60.0)]], HEAD, RAD, min_length=5.0)["count"] == 2
    # y = 100 stays 4 radii away: nothing beside, all far
    assert beside_line_bend(mesh, H, W, [[_hline(100.0)]], HEAD, RAD)["count"] == 0
    assert line_bend(mesh, H, W, [[_hline(100.0)]], HEAD, RAD)["count"] == 1


def test_no_heads_nothing_beside():
    mesh = _bump_mesh(0.0)
    out = beside_line_bend(mesh, H, W, [[_hline(75.0)]], np.zeros((1, 0, 2)), np.zeros((1, 0)))
    assert out["count"] == 0 and np.isnan(out["p95"])
