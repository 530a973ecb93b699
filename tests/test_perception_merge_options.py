"""LineTracker's merging options: defaults, scaling with the frame, and bad values."""

import pytest

from jaxwarp.perception import LineTracker


def test_defaults_merge_and_scale_with_the_frame():
    lt = LineTracker()
    assert lt.merge and lt.max_fragments == 450
    assert LineTracker(merge=False).max_fragments == 300  # the tracker as it was before merging
    assert LineTracker(max_lines=120).max_fragments == 120
    assert lt.merge_gap_for(480, 640) == pytest.approx(144.0)
    assert lt.bridge_gap_for(768, 1024) == pytest.approx(76.8)
    assert lt.fragment_length_for(480, 640) == pytest.approx(0.5 * lt.min_length_for(480, 640))
    assert LineTracker(merge=False).fragment_length_for(480, 640) == lt.min_length_for(480, 640)


@pytest.mark.parametrize("option, value, words", [
    ("merge_hold", 0.5, "merge_hold must be >= 1"),
    ("merge_offset", -1.0, "merge_offset must be a finite number >= 0"),
    ("merge_gap", float("nan"), "merge_gap must be a finite number >= 0"),
    ("bridge_gap", float("inf"), "bridge_gap must be a finite number >= 0"),
    ("max_lines", -3, "max_lines must be an integer >= 0"),
    ("max_lines", 2.5, "max_lines must be an integer >= 0"),
])
def test_bad_options_are_named(option, value, words):
    with pytest.raises(ValueError, match=words):
        LineTracker(**{option: value})
