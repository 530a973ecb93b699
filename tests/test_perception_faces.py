"""CenterFace detection on real faces placed in wide-angle frames."""

import numpy as np
import pytest

from jaxwarp.perception import FaceDetector, box_iou
from jaxwarp.testing import FaceMotion, astronaut_face, lfw_face, render_clip, vary_face

# The astronaut's face in skimage.data.astronaut(), 512x512.
ASTRONAUT_BOX = np.array([184.0, 60.0, 271.0, 174.0])


@pytest.fixture(scope="module")
def detector():
    return FaceDetector()


def matched(truth: dict, dets: np.ndarray, thr: float = 0.4) -> int:
    if not truth or len(dets) == 0:
        return 0
    iou = box_iou(np.stack(list(truth.values())), dets[:, :4])
    return int((iou.max(axis=1) >= thr).sum())


def test_astronaut_portrait(detector):
    from skimage import data

    dets = detector.detect(data.astronaut())
    assert dets.shape == (1, 5)
    assert box_iou(ASTRONAUT_BOX[None], dets[:, :4])[0, 0] > 0.8
    assert dets[0, 4] > 0.8


def test_input_size_is_a_multiple_of_32(detector):
    for h, w in [(480, 640), (768, 1024), (1080, 1920), (37, 51)]:
        nh, nw = detector.input_size(h, w)
        assert nh % 32 == 0 and nw % 32 == 0 and nh >= 32 and nw >= 32


def test_small_corner_and_half_outside_faces_in_a_wide_angle_frame(detector):
    ast = astronaut_face()
    motions = [
        FaceMotion(vary_face(ast, 1), (0.13, 0.15), (0.13, 0.15), 0.035),  # top-left corner, stretched
        FaceMotion(vary_face(ast, 2), (0.87, 0.85), (0.87, 0.85), 0.04),  # bottom-right corner
        FaceMotion(vary_face(ast, 3), (0.965, 0.40), (0.965, 0.40), 0.10),  # cut by the right border
        FaceMotion(vary_face(ast, 4), (0.50, 0.50), (0.50, 0.50), 0.12),  # centre
        FaceMotion(vary_face(ast, 5), (0.35, 0.88), (0.35, 0.88), 0.035),  # ~30 px wide, bottom
    ]
    frames, truth = render_clip(768, 1024, motions, 1, fov_deg=100)
    boxes, vis = truth.boxes[0], truth.visible[0]
    assert 0.3 < vis[2] < 0.8  # really half outside
    widths = {k: b[2] - b[0] for k, b in boxes.items()}
    assert min(widths.values()) < 32  # really small
    dets = detector.detect(frames[0])
    assert matched(boxes, dets) == len(boxes)
    assert len(dets) == len(boxes)  # and nothing else


def test_ten_faces_at_once(detector):
    ast = astronaut_face()
    motions = []
    for k in range(10):
        c = (0.1 + 0.2 * (k % 5), 0.28 + 0.45 * (k // 5))
        motions.append(FaceMotion(vary_face(ast, k), c, c, 0.06 + 0.01 * (k % 3), roll=(-10, 0, 10)[k % 3]))
    frames, truth = render_clip(768, 1024, motions, 1)
    dets = detector.detect(frames[0])
    assert matched(truth.boxes[0], dets) == 10
    assert len(dets) == 10


def test_twenty_different_people(detector):
    # Twenty LFW faces (skimage.data.lfw_subset) of different people, about 58 px across.
    motions = []
    for k in range(20):
        c = (0.1 + 0.2 * (k % 5), 0.14 + 0.24 * (k // 5))
        motions.append(FaceMotion(lfw_face(k * 5, 100), c, c, 0.12))
    frames, truth = render_clip(480, 640, motions, 1, fov_deg=70)
    dets = detector.detect(frames[0])
    assert matched(truth.boxes[0], dets) == 20
    assert len(dets) == 20


def test_frame_without_faces(detector):
    frames, _ = render_clip(480, 640, [], 1, seed=3)
    assert detector.detect(frames[0]).shape == (0, 5)
    assert detector.detect(np.zeros((480, 640, 3), np.uint8)).shape == (0, 5)
