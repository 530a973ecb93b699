"""frame_data: face regions (2x box, intersected with the mask), per-face weights, dropped and
clipped boxes."""

import math

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, validate_boxes
from jaxwarp.projection import stereographic_mesh, uniform_grid

# 16 x 12 px, 4 x 5 vertices: cells 4 x 4, x in {0, 4, 8, 12, 16}, y in {0, 4, 8, 12}
H, W, FOCAL = 12, 16, 10.0
HARD = make_config("paper", height=H, width=W, rows=4, cols=5)  # region_softness 0
SOFT = HARD.replace(region_softness=1.0)
R_MAX = 0.5 * math.hypot(W, H)  # 10: centre to corner

# box (6, 4, 10, 8): centre (8, 6), 4 x 4; 2x: [4, 12] x [2, 10]
CENTRE_BOX = (7, 6.0, 4.0, 10.0, 8.0)


def test_binary_region_is_the_2x_box():
    fd = frame_data(HARD, FOCAL, [CENTRE_BOX])
    want = np.zeros((4, 5))
    want[1:3, 1:4] = 1.0  # y in {4, 8}, x in {4, 8, 12}
    assert fd.num_faces == 1 and fd.face_ids.tolist() == [7]
    np.testing.assert_array_equal(fd.face_member[0], want)
    # the region is symmetric about the image centre and so is its stereographic image
    np.testing.assert_allclose(fd.face_centre[0], [8.0, 6.0], atol=1e-12)


def test_binary_region_with_a_mask_is_box_and_mask():
    mask = np.zeros((H, W), bool)
    mask[:, :9] = True  # pixel columns 0..8: the vertices at x = 4, 8 sample it, x = 12 does not
    fd = frame_data(HARD, FOCAL, [CENTRE_BOX], mask)
    want = np.zeros((4, 5))
    want[1:3, 1:3] = 1.0
    np.testing.assert_array_equal(fd.face_member[0], want)
    # the centre is the mean of the stereographic positions of those 4 vertices
    stereo = stereographic_mesh(uniform_grid(H, W, 4, 5), H, W, FOCAL)
    np.testing.assert_allclose(fd.face_centre[0], stereo[1:3, 1:3].reshape(-1, 2).mean(0),
                               rtol=1e-12)


def test_soft_region_is_the_covered_fraction_of_the_dual_cell():
    # softness 1: the dual cell of vertex (x, y) is [x-2, x+2] x [y-2, y+2] (area 16).
    # (4, 4): [4, 6] x [2, 6] of it is in the box: 8 / 16 = 0.5; (8, 4): all of it: 1;
    # (12, 4): [10, 12] x [2, 6]: 0.5; (4, 0): [2, 6] x [-2, 2] meets the box on a line only: 0
    fd = frame_data(SOFT, FOCAL, [CENTRE_BOX])
    want = np.zeros((4, 5))
    want[1:3, 1:4] = [0.5, 1.0, 0.5]
    np.testing.assert_allclose(fd.face_member[0], want, atol=1e-12)


def test_soft_region_with_a_mask():
    mask = np.zeros((H, W), bool)
    mask[:, :11] = True  # pixel columns 0..10
    # (8, 4): cell columns 6..9 all on the mask: 16 / 16 = 1; (12, 4): box-and-cell is columns
    # 10..11, of which column 10 is on the mask: 4 / 16 = 0.25; (4, 4): 0.5 as without the mask
    fd = frame_data(SOFT, FOCAL, [CENTRE_BOX], mask)
    want = np.zeros((4, 5))
    want[1:3, 1:4] = [0.5, 1.0, 0.25]
    np.testing.assert_allclose(fd.face_member[0], want, atol=1e-12)


def test_radial_weight():
    # box (11, 5, 15, 9): centre (13, 7), r_k = |(5, 1)| = sqrt(26) = 5.0990195,
    # w = tanh(2 r_k / r_max) = tanh(1.0198039) = 0.7697867
    fd = frame_data(HARD, FOCAL, [(0, 11.0, 5.0, 15.0, 9.0)])
    assert fd.num_faces == 1
    np.testing.assert_allclose(fd.face_weight, [math.tanh(2 * math.sqrt(26.0) / R_MAX)],
                               rtol=1e-12)
    np.testing.assert_allclose(fd.face_weight, [0.7697867], atol=1e-7)
    # a face at the image centre has weight tanh(0) = 0
    assert frame_data(HARD, FOCAL, [CENTRE_BOX]).face_weight.tolist() == [0.0]


def test_faces_with_fewer_than_three_region_vertices_are_dropped():
    # box (7, 5, 9, 7): 2x [6, 10] x [4, 8]: only (8, 4) and (8, 8): dropped
    fd = frame_data(HARD, FOCAL, [(1, 7.0, 5.0, 9.0, 7.0), CENTRE_BOX])
    assert fd.face_ids.tolist() == [7]
    assert fd.face_member.shape == (1, 4, 5) and fd.face_weight.shape == (1,)
    # box (6, 3, 10, 5): 2x [4, 12] x [2, 6]: (4, 4), (8, 4), (12, 4): exactly 3, kept
    fd = frame_data(HARD, FOCAL, [(2, 6.0, 3.0, 10.0, 5.0)])
    assert fd.face_ids.tolist() == [2] and fd.face_member.sum() == 3.0
    # with nothing kept the arrays are empty, not missing
    fd = frame_data(HARD, FOCAL, [(1, 7.0, 5.0, 9.0, 7.0)])
    assert fd.num_faces == 0
    assert fd.face_member.shape == (0, 4, 5) and fd.face_centre.shape == (0, 2)


def test_boxes_are_clipped():
    # (-4, 2, 6, 8) is clipped to (0, 2, 6, 8): centre (3, 5), r_k = |(-5, -1)| = sqrt(26)
    fd = frame_data(HARD, FOCAL, [(3, -4.0, 2.0, 6.0, 8.0)])
    np.testing.assert_array_equal(fd.face_boxes, [[0.0, 2.0, 6.0, 8.0]])
    np.testing.assert_allclose(fd.face_weight, [math.tanh(2 * math.sqrt(26.0) / R_MAX)])
    # 2x of the clipped box: [-3, 9] x [-1, 11] -> x in {0, 4, 8}, y in {0, 4, 8}
    want = np.zeros((4, 5))
    want[:3, :3] = 1.0
    np.testing.assert_array_equal(fd.face_member[0], want)


def test_validate_boxes():
    assert validate_boxes([(5, -1, -2, 20, 30)], H, W) == [(5, 0.0, 0.0, 16.0, 12.0)]
    assert validate_boxes([(5, 17, 2, 20, 8)], H, W) == []  # wholly outside: dropped
    for bad in [(0, 6, 2, 6, 8), (0, 6, 2, 5, 8), (0, 2, 8, 6, 8)]:
        with pytest.raises(ValueError, match="x1 > x0 and y1 > y0"):
            validate_boxes([bad], H, W)
    with pytest.raises(ValueError, match="non-finite"):
        validate_boxes([(0, 1, 2, np.inf, 8)], H, W)
    with pytest.raises(ValueError, match="track_id, x0, y0, x1, y1"):
        validate_boxes([(1, 2, 3, 4)], H, W)


def test_bad_arguments():
    with pytest.raises(ValueError, match="x1 > x0"):
        frame_data(HARD, FOCAL, [(0, 8.0, 2.0, 4.0, 8.0)])
    with pytest.raises(ValueError, match="focal"):
        frame_data(HARD, 0.0, [])
    with pytest.raises(ValueError, match="mask"):
        frame_data(HARD, FOCAL, [CENTRE_BOX], np.ones((W, H), bool))
    with pytest.raises(ValueError, match="lines"):
        frame_data(HARD, FOCAL, [], None, np.zeros((2, 3)))


def test_stereo_and_no_faces():
    fd = frame_data(HARD, FOCAL)
    np.testing.assert_array_equal(fd.stereo, stereographic_mesh(uniform_grid(H, W, 4, 5), H, W,
                                                                FOCAL))
    assert fd.focal == FOCAL and fd.num_faces == 0 and fd.num_pieces == 0
