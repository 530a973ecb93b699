"""Emitting merged lines: an end near the frame border is extended to it, within limits."""

import numpy as np
import pytest

from jaxwarp.perception import line_segments

H, W = 200, 300


def emit(seg, exclude=None, reach=30.0):
    seg = np.asarray(seg, float).reshape(-1, 4)
    return line_segments(seg, np.zeros(len(seg), np.int64), exclude, frame=(H, W), border_reach=reach)[0]


def test_an_end_near_the_border_is_extended_to_it():
    # y = 100: ends 12 px from the left border and 20 px from the right one
    out = emit([12.0, 100.0, 280.0, 100.0])
    np.testing.assert_allclose(out, [[0.0, 100.0, 300.0, 100.0]], atol=1e-9)
    # a slanted line reaches the border where its line leaves the frame: y = 50 + 0.1 x
    out = emit([10.0, 51.0, 280.0, 78.0])
    np.testing.assert_allclose(out, [[0.0, 50.0, 300.0, 80.0]], atol=1e-9)


def test_no_extension_beyond_the_reach_or_longer_than_the_stretch():
    out = emit([40.0, 100.0, 280.0, 100.0], reach=30.0)  # 40 px from the left border: too far
    np.testing.assert_allclose(out[0, :2], [40.0, 100.0])
    assert out[0, 2] == pytest.approx(300.0)
    out = emit([20.0, 100.0, 35.0, 100.0], reach=30.0)  # a 15 px piece is not stretched by 20 px
    np.testing.assert_allclose(out, [[20.0, 100.0, 35.0, 100.0]])


def test_no_extension_over_an_excluded_region():
    exclude = np.zeros((H, W), bool)
    exclude[90:110, 0:6] = True  # a face region at the left border, over the line
    out = emit([12.0, 100.0, 280.0, 100.0], exclude)
    np.testing.assert_allclose(out, [[12.0, 100.0, 300.0, 100.0]], atol=1e-9)
