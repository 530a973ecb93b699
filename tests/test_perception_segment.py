"""Subject segmentation: mask format, temporal stabilisation, and the crop pass for small faces."""

import numpy as np
import pytest

from jaxwarp.perception import SubjectSegmenter, face_region
from jaxwarp.testing import FaceMotion, astronaut_face, render_clip, vary_face


def test_mask_is_a_frame_sized_bool_array():
    from skimage import data

    img = data.astronaut()[:, :, :]
    mask = SubjectSegmenter().update(img[:480, :500])
    assert mask.shape == (480, 500) and mask.dtype == bool
    assert 0.3 < mask.mean() < 0.9


def test_model_choice_follows_the_aspect_ratio():
    seg = SubjectSegmenter()
    assert seg.model_for(768, 1024) == "landscape"
    assert seg.model_for(1080, 1920) == "landscape"
    assert seg.model_for(512, 512) == "square"
    with pytest.raises(ValueError):
        SubjectSegmenter(model="portrait")


class Scripted(SubjectSegmenter):
    """A segmenter whose network output is scripted, to test the temporal blend alone."""

    def __init__(self, outputs, **kw):
        super().__init__(**kw)
        self.outputs = list(outputs)

    def probability(self, frame):
        return np.full((144, 256), self.outputs.pop(0), np.float32)


def test_previous_mask_carries_where_the_network_hesitates():
    frame = np.zeros((144, 256, 3), np.uint8)
    seg = Scripted([0.9, 0.45, 0.45, 0.45])
    assert seg.update(frame).all()
    # 0.45 alone is background; blended with the previous frame it stays subject for a while.
    assert seg.update(frame).all()
    assert SubjectSegmenter.update(Scripted([0.45]), frame).sum() == 0


def test_confident_changes_are_followed_at_once():
    frame = np.zeros((144, 256, 3), np.uint8)
    seg = Scripted([0.95, 0.02])
    assert seg.update(frame).all()
    assert not seg.update(frame).any()


def test_reset_and_min_weight_one_disable_the_memory():
    frame = np.zeros((144, 256, 3), np.uint8)
    seg = Scripted([0.9, 0.45], min_weight=1.0)
    seg.update(frame)
    assert not seg.update(frame).any()
    seg = Scripted([0.9, 0.45])
    seg.update(frame)
    seg.reset()
    assert not seg.update(frame).any()


def test_crop_pass_segments_small_wide_angle_faces():
    ast = astronaut_face()
    motions = [
        FaceMotion(vary_face(ast, 2), (0.85, 0.22), (0.85, 0.22), 0.10),
        FaceMotion(vary_face(ast, 3), (0.12, 0.85), (0.12, 0.85), 0.07),
        FaceMotion(vary_face(ast, 5), (0.45, 0.45), (0.45, 0.45), 0.08),
    ]
    frames, truth = render_clip(768, 1024, motions, 1)
    faces = [(k, *b) for k, b in truth.boxes[0].items()]
    gt = face_region(faces, truth.masks[0])
    scores = {}
    for name, use in (("plain", None), ("crops", faces)):
        seg = SubjectSegmenter(max_crops=4)
        region = face_region(faces, seg.update(frames[0], use))
        scores[name] = (region & gt).sum() / (region | gt).sum()
    assert scores["crops"] > 0.85
    assert scores["crops"] > scores["plain"] + 0.05
