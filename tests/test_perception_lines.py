"""Line tracking: LSD outside the face regions, forward-backward LK, 2 px / 1 degree rules.

With merging on (the default) the segments of one merged line share an id, so positions are
compared per id, as the set of that id's segments.
"""

import cv2
import numpy as np
import pytest

from jaxwarp.perception import LineTracker, split_outside
from jaxwarp.testing import line_background

H, W = 360, 480


@pytest.fixture(scope="module")
def scene():
    return line_background(H, W, seed=2, margin=40)


def view(scene, dx=0.0, dy=0.0, angle=0.0):
    """The scene seen through a W x H window shifted by (dx, dy) and rotated by ``angle`` degrees."""
    m = cv2.getRotationMatrix2D((W / 2 + 40, H / 2 + 40), angle, 1.0)
    m[:, 2] -= (40 + dx, 40 + dy)
    return cv2.warpAffine(scene, m, (W, H), flags=cv2.INTER_LINEAR)


def lengths(seg):
    return np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])


def by_id(seg, ids):
    """Each id's segments, in the order they were returned."""
    return {int(i): seg[ids == i] for i in np.unique(ids)}


def test_lsd_finds_a_known_edge_in_frame_coordinates():
    img = np.full((H, W), 200, np.uint8)
    img[180:, 100:400] = 40  # a horizontal edge at y = 180 from x = 100 to 400
    seg = LineTracker(detect_side=W).detect(img)
    assert seg.ndim == 2 and seg.shape[1] == 4
    horiz = seg[np.abs(seg[:, 3] - seg[:, 1]) < 1]
    long = horiz[lengths(horiz) > 250]
    assert len(long) >= 1
    assert np.allclose(long[:, [1, 3]], 180.0, atol=1.0)
    assert long[:, [0, 2]].min() < 110 and long[:, [0, 2]].max() > 390


def test_static_scene_keeps_ids_and_positions(scene):
    lt = LineTracker()
    frame = view(scene)
    a = lt.update(frame)
    assert len(a) >= 10
    assert (lengths(a) >= lt.min_length_for(H, W)).all()
    a = by_id(a, lt.ids)
    for _ in range(3):
        b = lt.update(frame)
    b = by_id(b, lt.ids)
    kept = [i for i in a if i in b]
    assert len(kept) > 0.9 * len(a)
    assert all(a[i].shape == b[i].shape for i in kept)
    assert max(np.abs(b[i] - a[i]).max() for i in kept) < 0.5


def test_lines_follow_a_pan(scene):
    lt = LineTracker()
    a = lt.update(view(scene))
    a = by_id(a, lt.ids)
    b = lt.update(view(scene, dx=3.0, dy=-2.0))  # the camera moves: the scene shifts by (-3, +2)
    b = by_id(b, lt.ids)
    moved = np.concatenate([b[i] - a[i] for i in a if i in b and b[i].shape == a[i].shape])
    assert len(moved) > 0.7 * sum(len(v) for v in a.values())
    assert np.median(moved[:, [0, 2]]) == pytest.approx(-3.0, abs=0.3)
    assert np.median(moved[:, [1, 3]]) == pytest.approx(2.0, abs=0.3)


def test_rotation_beyond_one_degree_drops_every_line(scene):
    lt = LineTracker(detect_every=5)
    assert len(lt.update(view(scene))) > 0
    assert len(lt.update(view(scene, angle=2.0))) == 0  # no detection on this frame: all dropped
    lt = LineTracker(detect_every=5)
    a = lt.update(view(scene))
    b = lt.update(view(scene, angle=0.4))
    assert len(b) > 0.7 * len(a)


def test_forward_backward_failure_drops_lines(scene):
    lt = LineTracker(detect_every=5)
    assert len(lt.update(view(scene))) > 0
    noise = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    assert len(lt.update(noise)) == 0


def test_new_lines_are_detected_as_they_appear(scene):
    lt = LineTracker(detect_every=2)
    blank = np.full((H, W, 3), 128, np.uint8)
    assert len(lt.update(blank)) == 0
    lt.update(view(scene))  # no detection on this frame
    assert len(lt.update(view(scene))) >= 10  # the next detection finds them


def test_lines_stay_outside_the_excluded_region(scene):
    exclude = np.zeros((H, W), bool)
    exclude[100:260, 150:330] = True
    lt = LineTracker()
    frames = [view(scene, dx=k) for k in range(4)]
    for f in frames:
        seg = lt.update(f, exclude)
        assert len(seg) > 0
        t = np.linspace(0, 1, 200)[:, None]
        for x0, y0, x1, y1 in seg:
            xs, ys = x0 + (x1 - x0) * t, y0 + (y1 - y0) * t
            inside = exclude[np.clip(ys.astype(int), 0, H - 1), np.clip(xs.astype(int), 0, W - 1)]
            assert not inside.any()


def test_split_outside_cuts_a_segment_around_a_region():
    exclude = np.zeros((100, 200), bool)
    exclude[:, 80:120] = True
    pieces, parent = split_outside(np.array([[10.5, 50.5, 190.5, 50.5]]), exclude, 20.0)
    assert len(pieces) == 2 and (parent == 0).all()
    assert pieces[0][2] < 80 and pieces[1][0] >= 120
    pieces, _ = split_outside(np.array([[70.5, 50.5, 130.5, 50.5]]), exclude, 20.0)
    assert len(pieces) == 0  # both leftovers shorter than the minimum
