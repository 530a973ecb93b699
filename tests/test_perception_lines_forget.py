"""A fragment lives `forget_after` frames after the detection it comes from: one that no later
detection covers is dropped then, though the flow still tracks it; one that detections keep
covering stays."""

import cv2
import numpy as np
import pytest

from jaxwarp.perception import LineTracker


def wall():
    """A still frame: a grey wall with one dark band across it."""
    img = np.full((120, 160, 3), 170, np.uint8)
    rng = np.random.default_rng(0)
    img += rng.integers(0, 12, img.shape, dtype=np.uint8)  # texture, for the flow
    cv2.line(img, (10, 40), (150, 70), (40, 40, 40), 4, cv2.LINE_AA)
    return img


@pytest.mark.parametrize("forget", [6, 12])
def test_a_fragment_no_detection_covers_is_dropped_after_forget_after_frames(forget):
    lt = LineTracker(detect_every=30, forget_after=forget)  # one detection, at frame 0
    img = wall()
    counts = [len(lt.update(img)) for _ in range(20)]
    assert all(c > 0 for c in counts[:forget])  # tracked while young
    assert counts[forget:] == [0] * (20 - forget)  # then forgotten, though the flow still holds it
    assert len(lt.fragments) == 0


def test_a_fragment_detections_keep_covering_stays():
    lt = LineTracker(detect_every=3, forget_after=6)
    img = wall()
    counts = [len(lt.update(img)) for _ in range(20)]
    assert min(counts) > 0
    assert (lt._frame - lt.fragment_born < 6).all()  # every fragment from a recent detection


def test_forget_after_and_merge_memory_are_checked():
    with pytest.raises(ValueError, match="forget_after"):
        LineTracker(forget_after=0)
    with pytest.raises(ValueError, match="merge_memory"):
        LineTracker(merge_memory=0)
    assert LineTracker(forget_after=9, merge_memory=3).window == 11
    assert LineTracker(merge=False).window is None
