"""What correct_video returns: shapes, dtypes, the grid convention, sequences, per-frame focal,
overrides and presets. Faces, masks and lines are given (no perception models run)."""

import numpy as np
import pytest

import jaxwarp

# the solver tests' common configuration: 160 x 120 px, 7 x 9 mesh (rows=7, cols=9 override the
# default 49 x 65), 2 frames; the paper preset's own 25 x 33 mesh
H, W, N, FOCAL = 120, 160, 2, 70.0
MESH = dict(rows=7, cols=9)
FACES = [[(0, 12.0, 14.0, 42.0, 50.0)], [(0, 14.0, 14.0, 44.0, 50.0)]]


def _frames():
    rng = np.random.default_rng(10)
    return rng.integers(0, 256, (N, H, W, 3), dtype=np.uint8)


def _given(faces=FACES):
    return dict(faces=faces, masks=np.ones((N, H, W), bool), lines=[np.zeros((0, 4))] * N)


@pytest.fixture(scope="module")
def result():
    return jaxwarp.correct_video(_frames(), FOCAL, **_given(), **MESH)


def test_shapes_and_dtypes(result):
    assert isinstance(result, jaxwarp.CorrectionResult)
    assert result.frames.shape == (N, H, W, 3) and result.frames.dtype == np.uint8
    assert result.meshes.shape == (N, 7, 9, 2)
    assert result.grid.shape == (7, 9, 2)
    assert result.error_px.shape == (N,) and result.converged
    assert result.image.shape == (H, W, 3)
    assert (result.config.rows, result.config.cols) == (7, 9)
    assert result.config.height == H and result.config.width == W
    assert sorted(result.similarity) == [0] and result.similarity[0].shape == (N, 4)


def test_grid_convention(result):
    # vertex (r, c) at (c W / (cols - 1), r H / (rows - 1)) = (20 c, 20 r)
    g = result.grid
    assert g[0, 0].tolist() == [0.0, 0.0] and g[-1, -1].tolist() == [160.0, 120.0]
    assert g[2, 3].tolist() == [60.0, 40.0]
    r, c = np.mgrid[0:7, 0:9]
    np.testing.assert_allclose(g[..., 0], c * W / 8)
    np.testing.assert_allclose(g[..., 1], r * H / 6)


def test_the_face_moves_the_mesh_and_the_picture(result):
    assert np.abs(result.meshes - result.grid).max() > 1.0
    assert np.any(result.frames != _frames())


def test_no_faces_leaves_the_frames_as_they_are():
    frames = _frames()
    res = jaxwarp.correct_video(frames, FOCAL, **_given([[], []]), **MESH)
    np.testing.assert_array_equal(res.meshes, np.broadcast_to(res.grid, res.meshes.shape))
    np.testing.assert_array_equal(res.frames, frames)


def test_a_sequence_of_frames_works_like_an_array(result):
    res = jaxwarp.correct_video(list(_frames()), FOCAL, **_given(), **MESH)
    np.testing.assert_array_equal(res.meshes, result.meshes)
    np.testing.assert_array_equal(res.frames, result.frames)


def test_per_frame_focal():
    frames = _frames()
    same = jaxwarp.correct_video(frames, [FOCAL, FOCAL], **_given(), mode="per_frame", **MESH)
    scalar = jaxwarp.correct_video(frames, FOCAL, **_given(), mode="per_frame", **MESH)
    np.testing.assert_array_equal(same.meshes, scalar.meshes)
    # per-frame mode decouples the frames: frame 1 with focal 90 is frame 1 of a run at 90
    # (to the solver's tolerance: the frames share one CG run)
    zoom = jaxwarp.correct_video(frames, [FOCAL, 90.0], **_given(), mode="per_frame", **MESH)
    at_90 = jaxwarp.correct_video(frames, 90.0, **_given(), mode="per_frame", **MESH)
    np.testing.assert_allclose(zoom.meshes[0], scalar.meshes[0], atol=0.01)
    np.testing.assert_allclose(zoom.meshes[1], at_90.meshes[1], atol=0.01)
    assert np.abs(zoom.meshes[1] - scalar.meshes[1]).max() > 0.1


def test_overrides_change_the_config(result):
    assert result.meshes.shape[1:3] == (7, 9)
    cfg = jaxwarp.make_config("default", height=H, width=W, face=32.0, rows=5, cols=6)
    assert (cfg.rows, cfg.cols, cfg.face) == (5, 6, 32.0)
    # the default mesh without overrides: 64 cells on the long side, square cells
    cfg = jaxwarp.make_config("default", height=H, width=W)
    assert (cfg.rows, cfg.cols) == (49, 65)


def test_paper_preset():
    res = jaxwarp.correct_video(_frames(), FOCAL, **_given(), preset="paper")
    assert res.meshes.shape == (N, 25, 33, 2) and res.grid.shape == (25, 33, 2)
    cfg = res.config
    assert (cfg.face, cfg.smooth, cfg.edge, cfg.boundary) == (4.0, 1.0, 2.0, 4.0)
    assert (cfg.line, cfg.coherence, cfg.temporal) == (64.0, 4.0, 16.0)
    assert res.converged


def test_correct_image():
    frame = _frames()[0]
    res = jaxwarp.correct_image(frame, FOCAL, faces=FACES[0], masks=np.ones((H, W), bool),
                                lines=np.zeros((0, 4)), **MESH)
    assert res.frames.shape == (1, H, W, 3) and res.image.shape == (H, W, 3)
    assert np.abs(res.meshes - res.grid).max() > 1.0
