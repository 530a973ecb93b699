"""Merging: the fragments of one straight line, with gaps and behind an occluder, become one line."""

import numpy as np
import pytest

from jaxwarp.energy import split_segments
from jaxwarp.perception import fit_lines, line_segments, merge_fragments

SLOPE, B = 0.05, 60.0  # the line y = 0.05 x + 60


def on_line(x0, x1, jitter=(0.0, 0.0)):
    """A fragment of the line from x0 to x1, its ends moved off the line by `jitter` px (normal)."""
    n = np.array([-SLOPE, 1.0]) / np.hypot(SLOPE, 1.0)
    a = np.array([x0, SLOPE * x0 + B]) + jitter[0] * n
    b = np.array([x1, SLOPE * x1 + B]) + jitter[1] * n
    return np.concatenate([a, b])


def fragments():
    """Fragments 30-60 px long, gaps of 2-25 px, a 140 px gap (a head) from x = 300 to 440."""
    xs = [(10, 50), (53, 100), (110, 160), (162, 220), (245, 298), (442, 490), (492, 540), (548, 600)]
    jit = [(0.3, -0.2), (-0.3, 0.1), (0.2, 0.3), (-0.1, -0.3), (0.3, 0.0), (-0.2, 0.2), (0.1, -0.3), (0.0, 0.3)]
    return np.array([on_line(a, b, j) for (a, b), j in zip(xs, jit)])


def test_total_least_squares_fit_by_hand():
    # (0,0)-(4,0) and (0,1)-(4,1): c = (2, 0.5); S_xx = 2 * 4 * 16/12 = 32/3, S_yy = 2 * 4 * 0.25 = 2,
    # S_xy = 0 -> direction (1, 0); end points at t = -2 and 2; support length 8.
    fit = fit_lines(np.array([[0.0, 0.0, 4.0, 0.0], [0.0, 1.0, 4.0, 1.0]]), np.array([0, 0]))
    np.testing.assert_allclose(fit.centre, [[2.0, 0.5]])
    np.testing.assert_allclose(fit.direction, [[1.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(fit.extent, [[-2.0, 2.0]])
    np.testing.assert_allclose(fit.length, [8.0])
    # one segment is its own fit: (1,1)-(4,5) has length 5, centre (2.5, 3), direction (0.6, 0.8)
    fit = fit_lines(np.array([[1.0, 1.0, 4.0, 5.0]]))
    np.testing.assert_allclose(fit.centre, [[2.5, 3.0]])
    np.testing.assert_allclose(fit.direction, [[0.6, 0.8]], atol=1e-12)
    np.testing.assert_allclose(fit.segments, [[1.0, 1.0, 4.0, 5.0]], atol=1e-12)


def test_length_weighting_of_the_fit():
    # a 10 px segment on y = 0 and a 2 px one on y = 1 (both along x): the centroid's y is
    # (10 * 0 + 2 * 1) / 12 = 1/6
    fit = fit_lines(np.array([[0.0, 0.0, 10.0, 0.0], [4.0, 1.0, 6.0, 1.0]]), np.array([0, 0]))
    assert fit.centre[0, 1] == pytest.approx(1.0 / 6.0)


def test_fragments_with_gaps_and_an_occluder_become_one_line():
    seg = fragments()
    labels = merge_fragments(seg, max_angle=2.0, max_offset=1.0, max_gap=160.0)
    assert (labels == 0).all()
    fit = fit_lines(seg, labels)
    assert np.degrees(np.arctan2(fit.direction[0, 1], fit.direction[0, 0])) == pytest.approx(
        np.degrees(np.arctan(SLOPE)), abs=0.1)
    # the fitted line passes within 0.2 px of the true one at both ends
    for x in (10.0, 600.0):
        t = (x - fit.centre[0, 0]) / fit.direction[0, 0]
        assert fit.centre[0, 1] + t * fit.direction[0, 1] == pytest.approx(SLOPE * x + B, abs=0.2)


def test_the_merged_line_is_emitted_on_one_line_with_one_normal():
    seg = fragments()
    labels = merge_fragments(seg, max_gap=160.0)
    exclude = np.zeros((200, 640), bool)
    yy, xx = np.mgrid[0:200, 0:640]
    exclude[np.hypot(xx + 0.5 - 370, yy + 0.5 - 78) < 68] = True  # a head over x = 302 .. 438
    out, owner = line_segments(seg, labels, exclude, bridge_gap=30.0)
    # small gaps bridged, the occluded gap left out: one stretch on either side of the head
    assert len(out) == 2 and (owner == 0).all()
    assert out[0][0] == pytest.approx(10.0, abs=0.5) and out[0][2] == pytest.approx(298.0, abs=0.5)
    assert out[1][0] == pytest.approx(442.0, abs=0.5) and out[1][2] == pytest.approx(600.0, abs=0.5)
    # every piece the line term sees has the same normal, and the two stretches are collinear
    _, _, normal = split_segments(out, 200, 640, 11, 33)
    assert len(normal) > 20  # 448 px of line over 20 px cells
    np.testing.assert_allclose(normal, np.broadcast_to(normal[0], normal.shape), atol=1e-12)
    n = normal[0]
    assert (out[1, :2] - out[0, :2]) @ n == pytest.approx(0.0, abs=1e-9)
    assert (out[1, 2:] - out[0, :2]) @ n == pytest.approx(0.0, abs=1e-9)


def test_without_exclusion_the_occluded_gap_is_bridged_only_when_short_enough():
    seg = fragments()
    labels = merge_fragments(seg, max_gap=160.0)
    out, _ = line_segments(seg, labels, None, bridge_gap=30.0)
    assert len(out) == 2  # 144 px > 30 px
    out, _ = line_segments(seg, labels, None, bridge_gap=150.0)
    assert len(out) == 1
    assert out[0][0] == pytest.approx(10.0, abs=0.5) and out[0][2] == pytest.approx(600.0, abs=0.5)


def test_a_gap_beyond_max_gap_keeps_two_lines():
    seg = fragments()
    labels = merge_fragments(seg, max_gap=100.0)  # the 144 px gap is too long
    left, right = seg[:, 0] < 300, seg[:, 0] > 300
    assert len(set(labels[left])) == 1 and len(set(labels[right])) == 1
    assert labels[left][0] != labels[right][0]
