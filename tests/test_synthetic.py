"""The synthetic scene generator: shapes, geometry of lines and heads, determinism."""

import numpy as np
import pytest

from jaxwarp.projection import focal_from_fov, stereographic_points
from jaxwarp.synthetic import Scene, make_scene

W, H, N = 160, 120, 5


@pytest.fixture(scope="module")
def scene() -> Scene:
    return make_scene(W, H, N, heads=3, seed=7)


def _luma(frame: np.ndarray) -> np.ndarray:
    return frame.astype(np.float64) @ np.array([0.299, 0.587, 0.114])


def _bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """img sampled at continuous points (pixel (i, j) centred at (j + 1/2, i + 1/2))."""
    x, y = pts[..., 0] - 0.5, pts[..., 1] - 0.5
    j, i = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - j, y - i
    j0, j1 = np.clip(j, 0, img.shape[1] - 1), np.clip(j + 1, 0, img.shape[1] - 1)
    i0, i1 = np.clip(i, 0, img.shape[0] - 1), np.clip(i + 1, 0, img.shape[0] - 1)
    return (img[i0, j0] * (1 - fx) * (1 - fy) + img[i0, j1] * fx * (1 - fy)
            + img[i1, j0] * (1 - fx) * fy + img[i1, j1] * fx * fy)


def test_shapes_and_dtypes(scene):
    k, p = 3, scene.landmarks.shape[2]
    assert scene.frames.shape == (N, H, W, 3) and scene.frames.dtype == np.uint8
    assert scene.masks.shape == (N, H, W) and scene.masks.dtype == bool
    assert (scene.height, scene.width, scene.n_frames) == (H, W, N)
    assert scene.focal == pytest.approx(focal_from_fov(105.0, H, W))
    assert len(scene.faces) == N and len(scene.lines) == N and len(scene.line_points) == N
    assert scene.landmarks.shape == scene.stereo_landmarks.shape == (N, k, p, 2) and p >= 10
    assert scene.head_radius.shape == scene.visible.shape == (N, k)
    assert scene.head_centres.shape == (N, k, 2) and scene.head_positions.shape == (N, k, 3)
    for n in range(N):
        assert scene.lines[n].ndim == 2 and scene.lines[n].shape[1] == 4 and len(scene.lines[n]) > 5
        for track, x0, y0, x1, y1 in scene.faces[n]:
            assert 0 <= track < k and 0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H
        for pts in scene.line_points[n]:
            assert pts.shape[1] == 2 and np.all(np.linalg.norm(np.diff(pts, axis=0), axis=1) <= 1.0 + 1e-9)


def test_head_size_follows_option(scene):
    # 60..100 px across at 640x480 scales to 15..25 px at 160x120 (a little larger off-axis).
    diameters = 2 * scene.head_radius[0]
    assert np.all(diameters > 14) and np.all(diameters < 32)


def test_reported_segments_lie_on_rendered_lines(scene):
    # Wall lines are dark: the luma profile across a reported segment, averaged along it, dips
    # deeply and its darkness centroid sits on the segment (a line off by half a pixel would fail).
    checked = 0
    offsets = np.linspace(-3.0, 3.0, 25)
    outer = np.abs(offsets) >= 2.5
    core = np.abs(offsets) <= 2.0
    for n in (0, N - 1):
        luma = _luma(scene.frames[n])
        for x0, y0, x1, y1 in scene.lines[n]:
            length = np.hypot(x1 - x0, y1 - y0)
            inside = min(x0, y0, x1, y1, W - x0, W - x1, H - y0, H - y1) > 4
            if length < 15 or not inside:
                continue
            d = np.array([x1 - x0, y1 - y0]) / length
            normal = np.array([-d[1], d[0]])
            t = np.linspace(0.1, 0.9, 41)[:, None]
            pts = np.array([x0, y0]) + t * (length * d)
            prof = _bilinear(luma, pts[:, None, :] + offsets[None, :, None] * normal).mean(axis=0)
            # The bricks either side may differ in brightness: remove the linear trend of the ends.
            trend = np.polyval(np.polyfit(offsets[outer], prof[outer], 1), offsets)
            dark = np.clip(trend - prof, 0, None)[core]
            assert dark.max() > 25, (n, (x0, y0, x1, y1), prof)
            centroid = np.sum(dark * offsets[core]) / np.sum(dark)
            assert abs(centroid) < 0.25, (n, (x0, y0, x1, y1), centroid)
            checked += 1
    assert checked >= 5


def test_segments_avoid_heads(scene):
    for n in range(N):
        for x0, y0, x1, y1 in scene.lines[n]:
            t = np.linspace(0, 1, 50)[:, None]
            pts = np.array([x0, y0]) + t * np.array([x1 - x0, y1 - y0])
            j = np.clip(pts[:, 0].astype(int), 0, W - 1)
            i = np.clip(pts[:, 1].astype(int), 0, H - 1)
            assert not scene.masks[n][i, j].any()


def test_head_centre_inside_box_and_mask(scene):
    for n in range(N):
        boxes = {b[0]: b[1:] for b in scene.faces[n]}
        for k in range(scene.visible.shape[1]):
            if not scene.visible[n, k]:
                continue
            cx, cy = scene.head_centres[n, k]
            x0, y0, x1, y1 = boxes[k]
            assert x0 < cx < x1 and y0 < cy < y1
            assert scene.masks[n, int(cy), int(cx)]
            # the box is tight around the silhouette: its width is about the head's diameter
            if 0 < x0 and x1 < W:
                assert 1.6 * scene.head_radius[n, k] < x1 - x0 < 3.0 * scene.head_radius[n, k]


def test_heads_move_toward_corners(scene):
    c = np.array([W / 2, H / 2])
    start = np.linalg.norm(scene.head_centres[0] - c, axis=-1)
    end = np.linalg.norm(scene.head_centres[-1] - c, axis=-1)
    assert np.all(end > start + 10)


def test_stereo_landmarks_are_stereographic_points(scene):
    expect = stereographic_points(scene.landmarks, H, W, scene.focal)
    np.testing.assert_allclose(scene.stereo_landmarks, expect, atol=1e-9)


def test_landmarks_on_the_face():
    # Landmarks of a head lie inside its silhouette mask.
    s = make_scene(W, H, 2, heads=2, seed=3, motion=0.0)
    for n in range(2):
        for k in range(2):
            pts = s.landmarks[n, k]
            assert s.masks[n][pts[:, 1].astype(int), pts[:, 0].astype(int)].all()


def test_deterministic_with_seed(scene):
    again = make_scene(W, H, N, heads=3, seed=7)
    np.testing.assert_array_equal(again.frames, scene.frames)
    np.testing.assert_array_equal(again.landmarks, scene.landmarks)
    assert again.faces == scene.faces
    other = make_scene(W, H, N, heads=3, seed=8)
    assert not np.array_equal(other.frames, scene.frames)


def test_options_zoom_drop_and_no_heads():
    z = make_scene(W, H, 8, heads=2, zoom=0.2, motion=0.3, drop_boxes=True, seed=1)
    assert np.shape(z.focal) == (8,) and z.focal[-1] == pytest.approx(1.2 * z.focal[0])
    np.testing.assert_allclose(z.stereo_landmarks[-1], stereographic_points(z.landmarks[-1], H, W, z.focal[-1]))
    n_boxes = [len(f) for f in z.faces]
    assert min(n_boxes) < 2 and z.visible.all()  # a box dropped, the ground truth kept
    empty = make_scene(W, H, 3, heads=0, seed=1)
    assert empty.faces == [[], [], []] and not empty.masks.any()
    assert empty.landmarks.shape[:2] == (3, 0)


def test_head_radius_matches_silhouette_area():
    # head_radius is the area-equivalent radius of the silhouette ellipse: pi r^2 = mask area.
    s = make_scene(320, 240, 2, heads=1, seed=2)
    for n in range(2):
        area = s.masks[n].sum()
        np.testing.assert_allclose(np.pi * s.head_radius[n, 0] ** 2, area, rtol=0.03)
