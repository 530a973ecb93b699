"""Face tracking on a clip of moving faces: ids are kept, boxes carried through an occlusion."""

import numpy as np
import pytest

from jaxwarp.perception import FaceTracker, box_iou
from jaxwarp.testing import FaceMotion, Occluder, astronaut_face, lfw_face, render_clip, vary_face

N = 30


@pytest.fixture(scope="module")
def clip():
    ast = astronaut_face()
    motions = [
        FaceMotion(vary_face(ast, 1), (0.20, 0.40), (0.60, 0.45), 0.15),  # A: crosses, occluded
        FaceMotion(vary_face(ast, 2), (0.85, 0.20), (0.80, 0.28), 0.10),  # B: corner
        FaceMotion(lfw_face(7, 120), (0.15, 0.80), (0.30, 0.75), 0.20, start=8),  # C: appears
        FaceMotion(vary_face(ast, 3), (0.10, 0.20), (-0.25, 0.22), 0.12),  # D: leaves at the left
    ]
    occ = (Occluder((0.25, 0.15, 0.52, 0.75), 12, 15),)
    frames, truth = render_clip(480, 640, motions, N, occluders=occ, pan=(0.5, 0.2))
    tracker = FaceTracker()
    faces, detected = [], []
    for f in frames:
        faces.append(tracker.update(f))
        detected.append(tracker.detected_last)
    return frames, truth, faces, detected


def ids_of(face_key, truth, faces, min_iou=0.4):
    """Per frame, the track id whose box best overlaps the true box of face ``face_key``."""
    out = {}
    for k, (gt, fs) in enumerate(zip(truth.boxes, faces)):
        if face_key not in gt or not fs:
            continue
        iou = box_iou(gt[face_key][None], np.array([f[1:] for f in fs]))[0]
        if iou.max() >= min_iou:
            out[k] = (fs[int(iou.argmax())][0], float(iou.max()))
    return out


def test_the_clip_has_an_occlusion_and_people_entering_and_leaving(clip):
    _, truth, _, _ = clip
    assert [truth.visible[k][0] for k in (12, 13, 14)] == [0.0, 0.0, 0.0]
    assert 2 not in truth.boxes[7] and 2 in truth.boxes[8]
    assert 3 in truth.boxes[0] and 3 not in truth.boxes[-1]


def test_every_visible_face_is_reported(clip):
    # A face that appears is found at the latest on the next key frame.
    _, truth, faces, _ = clip
    lag = FaceTracker().detect_every
    for key in range(4):
        seen = ids_of(key, truth, faces)
        first = min(k for k, vis in enumerate(truth.visible) if key in vis)
        for k, vis in enumerate(truth.visible):
            if vis.get(key, 0.0) >= 0.5 and k >= (first + lag if first else 0):
                assert k in seen, f"face {key} missed in frame {k}"


def test_each_person_keeps_one_id_and_ids_are_distinct(clip):
    _, truth, faces, _ = clip
    ids = {}
    for key in range(4):
        got = {i for i, _ in ids_of(key, truth, faces).values()}
        assert len(got) == 1, f"face {key} had ids {got}"
        ids[key] = got.pop()
    assert len(set(ids.values())) == 4
    first_ids = {f[0] for f in faces[0]}
    assert ids[2] not in first_ids  # the newcomer got a new id


def test_box_is_carried_through_the_occlusion(clip):
    _, truth, faces, _ = clip
    seen = ids_of(0, truth, faces, min_iou=0.5)
    before = seen[11][0]
    for k in (12, 13, 14):  # the face is hidden, the detector cannot see it
        assert k in seen and seen[k][0] == before


def test_track_ends_when_the_face_leaves(clip):
    _, truth, faces, _ = clip
    d_id = ids_of(3, truth, faces)[0][0]
    gone = [k for k, gt in enumerate(truth.boxes) if 3 not in gt]
    assert gone
    assert all(d_id not in {f[0] for f in faces[k]} for k in gone)


def test_detector_runs_on_key_frames_only(clip):
    _, _, _, detected = clip
    assert detected[0]
    assert sum(detected) <= 0.5 * N


def test_boxes_stay_inside_the_frame(clip):
    frames, _, faces, _ = clip
    h, w = frames.shape[1:3]
    for fs in faces:
        for _, x0, y0, x1, y1 in fs:
            assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h
