"""correct_video rejects bad input with a clear ValueError / TypeError naming the problem.

Faces, masks and lines are always given, so that no perception model runs."""

import numpy as np
import pytest

import jaxwarp

H, W, N = 12, 16, 2


def _frames(n=N, h=H, w=W):
    return np.zeros((n, h, w, 3), np.uint8)


def _given(n=N, h=H, w=W):
    return dict(faces=[[] for _ in range(n)], masks=np.zeros((n, h, w), bool),
                lines=[np.zeros((0, 4))] * n)


def _call(frames=None, focal=10.0, **kw):
    frames = _frames() if frames is None else frames
    args = _given(len(frames), *np.shape(frames)[1:3]) if len(frames) else _given(0)
    args.update(kw)
    return jaxwarp.correct_video(frames, focal, **args)


@pytest.mark.parametrize("frames, match", [
    (np.zeros((H, W, 3), np.uint8), r"\(N, H, W, 3\)"),  # one frame, not a video
    (np.zeros((N, H, W), np.uint8), r"\(N, H, W, 3\)"),  # grey
    (np.zeros((N, H, W, 4), np.uint8), r"\(N, H, W, 3\)"),  # RGBA
    ([np.zeros((H, W, 3), np.uint8), np.zeros((H, W + 1, 3), np.uint8)], "same shape"),
])
def test_frames_of_the_wrong_shape(frames, match):
    with pytest.raises(ValueError, match=match):
        jaxwarp.correct_video(frames, 10.0, **_given())


@pytest.mark.parametrize("dtype", [np.float32, np.uint16, np.int64, bool])
def test_frames_not_uint8(dtype):
    with pytest.raises(TypeError, match="uint8"):
        jaxwarp.correct_video(np.zeros((N, H, W, 3), dtype), 10.0, **_given())


def test_no_frames():
    with pytest.raises(ValueError, match="empty"):
        jaxwarp.correct_video(np.zeros((0, H, W, 3), np.uint8), 10.0, **_given(0))
    with pytest.raises(ValueError, match="empty"):
        jaxwarp.correct_video([], 10.0, **_given(0))


def test_frames_not_a_sequence():
    with pytest.raises(TypeError, match="frames"):
        jaxwarp.correct_video(42, 10.0, **_given())


@pytest.mark.parametrize("focal", [0.0, -5.0, [10.0, 0.0], float("nan"), float("inf"),
                                   [10.0, float("nan")]])
def test_bad_focal(focal):
    with pytest.raises(ValueError, match="focal must be finite and > 0"):
        _call(focal=focal)


@pytest.mark.parametrize("focal", [[10.0], [10.0, 10.0, 10.0], np.ones((2, 1))])
def test_focal_of_the_wrong_length(focal):
    with pytest.raises(ValueError, match="one float or 2 floats"):
        _call(focal=focal)


@pytest.mark.parametrize("box", [(0, 8.0, 2.0, 8.0, 9.0), (0, 9.0, 2.0, 8.0, 9.0),
                                 (0, 2.0, 9.0, 8.0, 9.0)])
def test_box_with_x1_not_after_x0(box):
    with pytest.raises(ValueError, match="box in frame 1 needs x1 > x0 and y1 > y0"):
        _call(faces=[[], [box]])


def test_bad_faces_masks_lines_per_frame():
    with pytest.raises(ValueError, match="faces must have one entry per frame"):
        _call(faces=[[]])
    with pytest.raises(ValueError, match="lines must have one entry per frame"):
        _call(lines=[np.zeros((0, 4))] * 3)
    with pytest.raises(ValueError, match="masks must be"):
        _call(masks=np.zeros((N, W, H), bool))
    with pytest.raises(ValueError, match="track_id, x0, y0, x1, y1"):
        _call(faces=[[(1.0, 2.0, 3.0, 4.0)], []])


class _Reached(Exception):
    pass


def test_lines_of_the_wrong_width(monkeypatch):
    # stop right after the per-frame data is built (no solve): the bad lines must be refused by
    # then, either by correct_video's checks or by frame_data's own (L, 4) check
    real = jaxwarp._api.frame_data

    def frame_data_then_stop(*args, **kwargs):
        real(*args, **kwargs)
        raise _Reached

    monkeypatch.setattr(jaxwarp._api, "frame_data", frame_data_then_stop)
    with pytest.raises(ValueError, match="lines"):
        _call(lines=[np.zeros((4, 5)), np.zeros((0, 4))])


def test_unknown_mode():
    with pytest.raises(ValueError, match="mode must be one of"):
        _call(mode="volume")


def test_unknown_preset():
    with pytest.raises(ValueError, match="unknown preset 'fast'"):
        _call(preset="fast")


def test_unknown_override():
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['lambda_f'\]"):
        _call(lambda_f=4.0)


@pytest.mark.parametrize("kw, match", [
    (dict(face=-1.0), "weight face"), (dict(line=float("nan")), "weight line"),
    (dict(boundary=0.0), "boundary"), (dict(rows=1), "at least 2x2"),
    (dict(past=-1), "past"), (dict(lookahead=1.5), "lookahead"),
    (dict(mode="sequential", lookahead=2, stride=4), "stride"), (dict(stride=0), "stride"),
    (dict(mode="full", stride=2), "stride"),
])
def test_bad_options(kw, match):
    with pytest.raises(ValueError, match=match):
        _call(**kw)


def test_boxes_partly_outside_are_clipped_and_work():
    # the solver tests' common configuration: 160 x 120, 7 x 9 mesh, 2 frames
    h, w = 120, 160
    frames = np.full((2, h, w, 3), 128, np.uint8)
    faces = [[(0, -10.0, -8.0, 30.0, 40.0)], [(0, -9.0, -8.0, 31.0, 40.0), (5, 150, 200, 170, 230)]]
    res = jaxwarp.correct_video(frames, 70.0, faces=faces, masks=np.ones((2, h, w), bool),
                                lines=[np.zeros((0, 4))] * 2, rows=7, cols=9)
    # clipped to the frame; the box wholly below the frame is dropped
    assert res.faces == [[(0, 0.0, 0.0, 30.0, 40.0)], [(0, 0.0, 0.0, 31.0, 40.0)]]
    assert res.converged and res.frames.shape == (2, h, w, 3)
    assert np.abs(res.meshes - res.grid).max() > 1.0  # the corner face is corrected
