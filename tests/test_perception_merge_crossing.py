"""Merging: two lines that cross at a small angle stay two lines."""

import numpy as np
import pytest

from jaxwarp.perception import merge_fragments


def dashes(angle_deg, centre=(320.0, 200.0), half=300.0, length=40.0, gap=10.0):
    """Fragments of the line through `centre` at `angle_deg`, and each one's position along it."""
    u = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    t = np.arange(-half, half - length + 1e-9, length + gap)
    a = np.asarray(centre) + t[:, None] * u
    return np.concatenate([a, a + length * u], axis=1), t + length / 2


@pytest.mark.parametrize("angle", [5.0, 3.0])
def test_lines_crossing_beyond_the_angle_limit_are_not_merged(angle):
    a, _ = dashes(0.0)
    b, _ = dashes(angle)
    labels = merge_fragments(np.concatenate([a, b]), max_angle=2.0, max_offset=1.0, max_gap=100.0)
    la, lb = labels[: len(a)], labels[len(a):]
    assert len(set(la)) == 1 and len(set(lb)) == 1
    assert la[0] != lb[0]


def test_lines_crossing_within_the_angle_limit_are_split_by_the_fit():
    # 1.5 degrees: fragments near the crossing lie within 1 px of both lines, so pairs join across
    # the two; the group's own fit then fails (the far ends are 8 px apart) and it is split.
    a, ta = dashes(0.0)
    b, tb = dashes(1.5)
    labels = merge_fragments(np.concatenate([a, b]), max_angle=2.0, max_offset=1.0, max_gap=100.0)
    la, lb = labels[: len(a)], labels[len(a):]
    far_a, far_b = la[np.abs(ta) > 60], lb[np.abs(tb) > 60]
    assert len(set(far_a)) == 1 and len(set(far_b)) == 1  # each line away from the crossing is one
    assert far_a[0] != far_b[0]
    assert not set(far_a) & set(lb[np.abs(tb) > 60])
