"""Splitting a long video: the segments' plan, the matching of face tracks between segments by
box overlap, and the join of the segments' records into one video's, worked out by hand."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.batch import Segment, join_records, match_tracks, plan_segments, relabel
from jaxwarp.energy import compact_frame


def test_plan_owns_every_frame_once_and_perceives_a_warm_up_before():
    assert plan_segments(100, 30, 8) == [
        Segment(0, (0, 30), (0, 30)), Segment(1, (22, 60), (30, 60)),
        Segment(2, (52, 100), (60, 100))]  # the 10-frame tail joins the segment before
    assert plan_segments(100, 30, 40)[1] == Segment(1, (0, 60), (30, 60))  # from frame 0
    assert plan_segments(45, 30, 8) == [Segment(0, (0, 45), (0, 45))]  # <= 1.5 segments
    assert [s.warmup for s in plan_segments(8, 3, 1)] == [0, 1, 1]
    with pytest.raises(ValueError):
        plan_segments(10, 0, 0)
    with pytest.raises(ValueError):
        plan_segments(10, 5, -1)


def test_tracks_match_by_mean_box_overlap_each_at_most_once():
    prev = {5: [(0, 0, 0, 10, 10), (1, 20, 0, 30, 10)], 6: [(0, 1, 0, 11, 10)]}
    cur = {5: [(7, 20, 0, 30, 10), (8, 0, 0, 10, 10), (9, 40, 40, 50, 50)],
           6: [(8, 1, 0, 11, 10)], 7: [(9, 0, 0, 10, 10)]}
    assert match_tracks(prev, cur) == {7: 1, 8: 0}  # 9 overlaps nothing in frames 5 and 6
    # IoU of [0, 10] and [5, 15] (same rows): 50 / 150 = 1/3 < 0.5
    assert match_tracks({0: [(0, 0, 0, 10, 10)]}, {0: [(3, 5, 0, 15, 10)]}) == {}
    assert match_tracks({0: [(0, 0, 0, 10, 10)]}, {0: [(3, 5, 0, 15, 10)]}, 0.3) == {3: 0}


def _rec(cfg, faces):
    return compact_frame(cfg, 50.0, faces)


def test_relabel_renames_the_ids_and_orders_the_faces_by_them():
    cfg = make_config("paper", height=48, width=64, rows=5, cols=7)
    faces = [(3, 2.0, 2.0, 22.0, 22.0), (4, 40.0, 20.0, 60.0, 40.0)]
    rec = _rec(cfg, faces)
    new, fs = relabel(rec, faces, {3: 9, 4: 1})
    assert fs == [(1, 40.0, 20.0, 60.0, 40.0), (9, 2.0, 2.0, 22.0, 22.0)]
    assert new.face_ids.tolist() == [1, 9]
    np.testing.assert_array_equal(new.face_boxes, rec.face_boxes[::-1])
    np.testing.assert_array_equal(new.member_box, rec.member_box[::-1])
    assert new.member[0] is rec.member[1] and new.face_weight[0] == rec.face_weight[1]


def test_join_gives_a_face_one_id_across_segments_and_a_new_face_a_new_id():
    cfg = make_config("paper", height=48, width=64, rows=5, cols=7)
    a, b = (0, 2.0, 2.0, 22.0, 22.0), (0, 40.0, 20.0, 60.0, 40.0)
    seg0 = {"emit": (0, 2), "records": [_rec(cfg, [a]), _rec(cfg, [a])],
            "faces": {0: [a], 1: [a]}}
    # segment 1's tracker saw the same face as its track 5 (warm-up frame 1), then a new one
    a5, b2 = (5, *a[1:]), (2, *b[1:])
    seg1 = {"emit": (2, 4), "records": [_rec(cfg, [a5]), _rec(cfg, [b2, a5])],
            "faces": {1: [a5], 2: [a5], 3: [b2, a5]}}
    records, faces = join_records([seg0, seg1])
    assert [r.face_ids.tolist() for r in records] == [[0], [0], [0], [0, 1]]
    assert faces[3] == [(0, *a[1:]), (1, *b[1:])]
    with pytest.raises(ValueError, match="starts at frame 3"):
        join_records([seg0, dict(seg1, emit=(3, 5))])


def test_a_segment_starts_perceiving_where_the_detectors_run_on_the_same_frames():
    from jaxwarp.batch._split import detection_period
    from jaxwarp.perception import FaceTracker, LineTracker

    assert detection_period() == 24  # faces every 8 frames, lines every 3: both every 24
    assert (FaceTracker().detect_every, LineTracker().detect_every) == (8, 3)
    segs = plan_segments(200, 50, 10, phase=24)
    assert [s.perceive for s in segs] == [(0, 50), (24, 100), (72, 150), (120, 200)]
    assert all(s.warmup >= 10 for s in segs[1:])
