"""Merging: two parallel lines a few px apart stay two lines."""

import numpy as np

from jaxwarp.perception import merge_fragments


def dashes(y, x0=20.0, x1=620.0, length=40.0, gap=8.0, reverse=False):
    """Fragments of the horizontal line at height y, left to right (or right to left)."""
    xs = np.arange(x0, x1 - length + 1e-9, length + gap)
    seg = np.stack([xs, np.full_like(xs, y), xs + length, np.full_like(xs, y)], axis=1)
    return seg[:, [2, 3, 0, 1]] if reverse else seg


def test_parallel_lines_three_px_apart_are_not_merged():
    a, b = dashes(100.0), dashes(103.0, x0=30.0)  # same direction (same edge polarity)
    labels = merge_fragments(np.concatenate([a, b]), max_angle=2.0, max_offset=1.0, max_gap=100.0)
    la, lb = labels[: len(a)], labels[len(a):]
    assert len(set(la)) == 1 and len(set(lb)) == 1  # each line is one line ...
    assert la[0] != lb[0]  # ... and they are two


def test_parallel_lines_two_and_a_half_px_apart_are_not_merged_even_with_hysteresis():
    a, b = dashes(100.0), dashes(102.5, x0=44.0)
    seg = np.concatenate([a, b])
    # each line was one line in the previous frame: the widened tolerance (1.5 px) holds only
    # fragments of one old line together, so the two stay apart
    prior = np.r_[np.zeros(len(a), np.int64), np.ones(len(b), np.int64)]
    labels = merge_fragments(seg, max_offset=1.0, max_gap=100.0, hold=1.5, prior=prior)
    assert len(set(labels[: len(a)])) == 1 and len(set(labels[len(a):])) == 1
    assert labels[0] != labels[-1]


def test_the_two_edges_of_a_thin_band_are_not_merged():
    # LSD orients a segment by its gradient: the two edges of a dark band 1.5 px wide run in
    # opposite directions. Within max_offset of each other, they stay apart by their direction.
    a, b = dashes(100.0), dashes(101.5, reverse=True)
    labels = merge_fragments(np.concatenate([a, b]), max_offset=2.0, max_gap=100.0)
    assert len(set(labels[: len(a)])) == 1 and len(set(labels[len(a):])) == 1
    assert labels[0] != labels[-1]


def test_a_fragment_half_a_px_off_joins_its_line():
    a = dashes(100.0)
    a[3, [1, 3]] += 0.5
    assert (merge_fragments(a, max_offset=1.0, max_gap=100.0) == 0).all()
