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
    with pytest.raises(ValueError, match=r"masks\[0\] must be \(H, W\)"):
        _call(masks=np.zeros((N, W, H), bool))
    with pytest.raises(ValueError, match="track_id, x0, y0, x1, y1"):
        _call(faces=[[(1.0, 2.0, 3.0, 4.0)], []])


def test_lines_of_the_wrong_width():
    with pytest.raises(ValueError, match=r"lines in frame 0 must be \(L, 4\)"):
        _call(lines=[np.zeros((4, 5)), np.zeros((0, 4))])


def test_ragged_lines():
    with pytest.raises(ValueError, match="lines in frame 1 must be .* ragged"):
        _call(lines=[np.zeros((0, 4)), [[0, 1, 2, 3], [0, 1, 2]]])


@pytest.mark.parametrize("focal", [None, "abc", b"10", True])
def test_focal_that_is_not_a_number(focal):
    with pytest.raises(TypeError, match="focal must be a number of pixels"):
        _call(focal=focal)


def test_per_frame_focal_that_is_not_a_number():
    with pytest.raises(TypeError, match=r"focal must be a number of pixels \(frame 1\)"):
        _call(focal=[10.0, "abc"])


def test_two_faces_with_one_track_id():
    box = (3, 1.0, 1.0, 6.0, 6.0)
    with pytest.raises(ValueError, match="two faces in frame 1 have track id 3"):
        _call(faces=[[], [box, (3, 8.0, 2.0, 14.0, 8.0)]])


@pytest.mark.parametrize("tid", [1.7, "1", None, float("nan")])
def test_track_ids_are_integers(tid):
    # 1.7 and 1.2 would both become track 1
    with pytest.raises(ValueError, match="track id in frame 0 must be an integer"):
        _call(faces=[[(tid, 1.0, 1.0, 6.0, 6.0)], []])


def test_integral_float_track_ids_are_accepted():
    h, w = 120, 160
    faces = [[(2.0, 10.0, 10.0, 50.0, 60.0)]] * 2
    res = jaxwarp.correct_video(np.zeros((2, h, w, 3), np.uint8), 70.0, faces=faces,
                                masks=np.ones((2, h, w), bool), lines=[np.zeros((0, 4))] * 2,
                                rows=7, cols=9)
    assert res.faces[0] == [(2, 10.0, 10.0, 50.0, 60.0)] and sorted(res.similarity) == [2]


@pytest.mark.parametrize("masks, error, match", [
    (np.full((N, H, W), np.nan), ValueError, r"masks\[0\] has NaN"),
    (np.full((N, H, W), "x"), TypeError, r"masks\[0\] must be bool or numbers"),
    ([np.zeros((H, W)), np.full((H, W), np.inf)], ValueError, r"masks\[1\] has NaN or inf"),
])
def test_masks_that_are_not_bool_or_finite(masks, error, match):
    with pytest.raises(error, match=match):
        _call(masks=masks)


@pytest.mark.parametrize("name", ["height", "width"])
def test_frame_size_cannot_be_overridden(name):
    with pytest.raises(ValueError, match=f"{name} cannot be overridden"):
        _call(**{name: 100})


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
    (dict(lookahead=float("nan")), "lookahead must be an integer"),
    (dict(past=float("inf")), "past must be an integer"), (dict(strength=1.5), "strength"),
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
