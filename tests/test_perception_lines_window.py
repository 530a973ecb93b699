"""The line tracker forgets: started at frame s (a multiple of its detection interval), it emits
from frame s + window on exactly the lines of a tracker that has run from frame 0, on a short
synthetic clip of a brick wall with heads passing in front (their face regions excluded)."""

import numpy as np

from jaxwarp import make_config, synthetic
from jaxwarp.perception import LineTracker, face_region
from jaxwarp.perception._frames import FlowFrame


def test_a_tracker_started_late_holds_the_lines_of_one_started_at_frame_0_after_its_window():
    lt = LineTracker()
    assert (lt.forget_after, lt.merge_memory, lt.window) == (24, 6, 29)
    s, n = 12, 12 + 29 + 9
    sc = synthetic.make_scene(320, 240, n_frames=n, seed=0, heads=2)
    cfg = make_config("default", height=240, width=320)
    regions = [face_region(sc.faces[k], sc.masks[k], cfg.face_expand) for k in range(n)]
    flows = [FlowFrame.from_rgb(f) for f in sc.frames]
    first, late = LineTracker(), LineTracker()
    same = []
    for k in range(n):
        a = first._update(flows[k], regions[k])
        if k >= s:
            b = late._update(flows[k], regions[k])
            same.append(a.shape == b.shape and np.array_equal(a, b))
            if k >= s + late.window:
                np.testing.assert_array_equal(a, b)
                np.testing.assert_array_equal(first.fragments, late.fragments)
                np.testing.assert_array_equal(first.fragment_born - s, late.fragment_born)
    assert len(a) > 50  # a wall of lines, not an empty frame
    assert not all(same[:12])  # the late tracker starts with other lines: the check is not vacuous
