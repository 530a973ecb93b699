"""The perception pipeline end to end, and the bad inputs it must take without error."""

import numpy as np
import pytest

from jaxwarp.perception import Observation, Perception, enlarge_box, face_region, perceive
from jaxwarp.testing import FaceMotion, astronaut_face, render_clip, vary_face


@pytest.fixture(scope="module")
def ast():
    return astronaut_face()


def test_process_returns_faces_mask_and_lines_outside_face_regions(ast):
    motions = [FaceMotion(vary_face(ast, 1), (0.35, 0.45), (0.45, 0.45), 0.18),
               FaceMotion(vary_face(ast, 2), (0.80, 0.25), (0.78, 0.30), 0.12)]
    frames, truth = render_clip(480, 640, motions, 4, pan=(1.0, 0.0))
    p = Perception()
    for f in frames:
        obs = p.process(f)
    assert isinstance(obs, Observation)
    assert len(obs.faces) == 2 and all(len(f) == 5 for f in obs.faces)
    assert obs.mask.shape == (480, 640) and obs.mask.dtype == bool
    assert obs.lines.ndim == 2 and obs.lines.shape[1] == 4 and len(obs.lines) > 5
    assert obs.line_ids.shape == (len(obs.lines),)
    np.testing.assert_array_equal(obs.face_region, face_region(obs.faces, obs.mask))
    assert obs.face_region.sum() > 0.5 * face_region(obs.faces, truth.masks[-1]).sum()
    t = np.linspace(0, 1, 100)[:, None]
    for x0, y0, x1, y1 in obs.lines:
        xs = np.clip((x0 + (x1 - x0) * t).astype(int), 0, 639)
        ys = np.clip((y0 + (y1 - y0) * t).astype(int), 0, 479)
        assert not obs.face_region[ys, xs].any()
    assert set(p.timings) == {"face_detection", "face_tracking", "segmentation", "lines"}


def test_enlarge_box_doubles_about_the_centre():
    assert enlarge_box((7, 10, 20, 30, 40)) == (0.0, 10.0, 40.0, 50.0)  # (id, x0, y0, x1, y1)
    assert enlarge_box((10, 20, 30, 40), 3.0) == (-10.0, 0.0, 50.0, 60.0)


def test_perceive_a_clip(ast):
    motions = [FaceMotion(vary_face(ast, 3), (0.3, 0.5), (0.6, 0.5), 0.2)]
    frames, _ = render_clip(240, 320, motions, 6)
    faces, masks, lines = perceive(frames)
    assert len(faces) == 6 and len(lines) == 6
    assert masks.shape == (6, 240, 320) and masks.dtype == bool
    assert all(len(f) == 1 for f in faces)
    assert len({f[0][0] for f in faces}) == 1  # one id all along


def test_video_without_faces_gives_empty_face_lists():
    frames, _ = render_clip(240, 320, [], 8, pan=(1.0, 1.0), seed=4)
    faces, masks, lines = perceive(frames)
    assert faces == [[] for _ in range(8)]
    assert masks.shape == (8, 240, 320)
    assert masks.mean() < 0.05
    assert all(seg.shape[1] == 4 for seg in lines)


def test_empty_clip():
    faces, masks, lines = perceive([])
    assert faces == [] and lines == [] and masks.shape == (0, 0, 0)


def test_ten_faces_and_a_face_cut_by_the_border(ast):
    motions = [FaceMotion(vary_face(ast, k), (0.1 + 0.2 * (k % 5), 0.28 + 0.45 * (k // 5)),
                          (0.1 + 0.2 * (k % 5), 0.28 + 0.45 * (k // 5)), 0.07) for k in range(10)]
    motions.append(FaceMotion(vary_face(ast, 11), (0.40, 0.98), (0.40, 0.98), 0.10))
    frames, truth = render_clip(768, 1024, motions, 3)
    assert all(truth.visible[0][k] == 1.0 for k in range(10))
    assert 0.3 < truth.visible[0][10] < 0.7  # the last face is cut by the border
    p = Perception()
    for f in frames:
        obs = p.process(f)
    assert len(obs.faces) == 11
    for _, x0, y0, x1, y1 in obs.faces:
        assert 0 <= x0 < x1 <= 1024 and 0 <= y0 < y1 <= 768


def test_grey_rgba_and_resized_frames_are_accepted():
    p = Perception()
    grey = np.full((120, 160), 90, np.uint8)
    assert p.process(grey).mask.shape == (120, 160)
    rgba = np.zeros((120, 160, 4), np.uint8)
    assert p.process(rgba).mask.shape == (120, 160)
    assert p.process(np.zeros((100, 90, 3), np.uint8)).mask.shape == (100, 90)  # size change


@pytest.mark.parametrize("bad", [np.zeros((10, 10, 3), np.float32), np.zeros((10, 10, 2), np.uint8),
                                 np.zeros((4, 10, 10, 3), np.uint8)])
def test_bad_frames_raise_value_error(bad):
    with pytest.raises(ValueError):
        Perception().process(bad)
