"""The face term's weight w_k = tanh(2 r_k / r_max) and a region's centre, by hand."""

import math

import numpy as np

from jaxwarp.energy import face_weight, region_centre


def test_a_face_at_the_centre_has_no_weight():
    assert face_weight((60.0, 40.0, 100.0, 80.0), 160, 120) == 0.0


def test_a_face_at_the_corner_has_weight_tanh_2():
    # centre (160, 120) of a 160 x 120 frame: r_k = 100 = r_max
    assert math.isclose(face_weight((150.0, 110.0, 170.0, 130.0), 160, 120), math.tanh(2.0))


def test_weight_halfway_along_the_diagonal():
    # centre (120, 90): r_k = hypot(40, 30) = 50, r_max = 100
    assert math.isclose(face_weight((110.0, 80.0, 130.0, 100.0), 160, 120), math.tanh(1.0))


def test_region_centre_is_the_membership_weighted_mean():
    stereo = np.zeros((2, 3, 2))
    stereo[..., 0] = [[0.0, 10.0, 20.0], [0.0, 10.0, 20.0]]
    stereo[..., 1] = [[0.0, 0.0, 0.0], [5.0, 5.0, 5.0]]
    member = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 2.0]])
    # x: (0 + 10 + 2 * 20) / 4 = 12.5; y: (0 + 0 + 2 * 5) / 4 = 2.5
    np.testing.assert_allclose(region_centre(member, stereo), [12.5, 2.5])
