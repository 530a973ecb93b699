"""Face back-fill: a track found late is followed back to the frames before it by the flow."""

import numpy as np
import pytest

from jaxwarp.perception import FaceBackfill, FaceDetector, FaceTracker, box_iou
from jaxwarp.testing import FaceMotion, astronaut_face, render_clip

N = 24
FOUND = 16  # the scripted detector reports the face from here: a key frame (every 8th)


class Scripted(FaceDetector):
    """A detector that reports the true box from frame FOUND on (the test sets `frame`)."""

    def __init__(self, boxes):
        super().__init__()
        self.boxes, self.frame = boxes, -1

    def detect(self, frame):
        if self.frame < FOUND:
            return np.zeros((0, 5), np.float32)
        return np.array([[*self.boxes[self.frame], 0.9]], np.float32)


@pytest.fixture(scope="module")
def clip():
    motion = FaceMotion(astronaut_face(), (0.30, 0.45), (0.70, 0.50), 0.25)
    frames, truth = render_clip(240, 320, [motion], N, pan=(0.3, 0.1))
    return frames, [b[0] for b in truth.boxes]


def run(clip, horizon, skip=()):
    frames, boxes = clip
    det = Scripted(boxes)
    fill = FaceBackfill(FaceTracker(detector=det), horizon)
    out = []
    for k, f in enumerate(frames):
        det.frame = k
        out += fill.skip(k, []) if k in skip else fill.push(f, k)
    return out + fill.flush(), fill


def test_every_frame_comes_out_once_in_order(clip):
    out, _ = run(clip, 8)
    assert [k for k, _ in out] == list(range(N))


def test_a_late_track_is_followed_back_to_the_first_frame(clip):
    out, fill = run(clip, 24)
    _, boxes = clip
    ids = {f[0] for _, fs in out for f in fs}
    assert len(ids) == 1  # one track, its id in the filled frames too
    for k, faces in out:
        assert len(faces) == 1, f"frame {k}: {faces}"
        iou = box_iou(np.array([faces[0][1:]]), boxes[k][None])[0, 0]
        assert iou > 0.7, f"frame {k}: IoU {iou:.2f} with the true box"
    assert fill.filled == FOUND


def test_the_frames_after_the_first_detection_are_the_trackers(clip):
    frames, boxes = clip
    det = Scripted(boxes)
    tracker = FaceTracker(detector=det)
    plain = []
    for k, f in enumerate(frames):
        det.frame = k
        plain.append(tracker.update(f))
    out, _ = run(clip, 24)
    for k in range(FOUND, N):
        assert out[k][1] == plain[k]


def test_the_horizon_bounds_how_far_back(clip):
    out, fill = run(clip, 5)
    assert fill.filled == 5
    assert [k for k, fs in out if fs] == list(range(FOUND - 5, N))


def test_a_frame_the_tracker_did_not_see_stops_the_flow(clip):
    out, fill = run(clip, 24, skip={9})
    assert [k for k, fs in out if fs] == list(range(10, N))
    # The tracker's key frames count the frames it saw: its third is frame 17 here.
    assert fill.filled == 17 - 10


def test_zero_horizon_releases_each_frame_at_once(clip):
    frames, boxes = clip
    fill = FaceBackfill(FaceTracker(detector=Scripted(boxes)), 0)
    assert [k for k, _ in fill.push(frames[0], 0)] == [0]
    assert fill.filled == 0


@pytest.mark.parametrize("horizon", [-1, 2.5, "8"])
def test_a_bad_horizon_is_an_error(horizon):
    with pytest.raises(ValueError, match="horizon"):
        FaceBackfill(FaceTracker(detector=FaceDetector()), horizon)
