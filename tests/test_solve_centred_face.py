"""A face exactly at the image centre has w_k = tanh(0) = 0 (Eq. face_term): no face term at all.
It must not break the solve of the other faces and frames in its block."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.projection import uniform_grid
from jaxwarp.solve import solve_meshes

# the solver tests' common clip: 160 x 120 px, 7 x 9 mesh; 2 frames -> blocks of T = 2
H, W, FOCAL = 120, 160, 70.0
CFG = make_config("default", height=H, width=W, rows=7, cols=9)
GRID = uniform_grid(H, W, 7, 9)
CORNER = (1, 12.0, 14.0, 42.0, 50.0)


def _frames(first_face):
    return [frame_data(CFG, FOCAL, [first_face]), frame_data(CFG, FOCAL, [CORNER])]


@pytest.mark.parametrize("mode", ["full", "per_frame"])
def test_face_just_off_centre(mode):
    # box (66, 42, 96, 78): centre (81, 60), r_k = 1, w_k = tanh(2 / 100) = 0.02: a weak face term
    frames = _frames((0, 66.0, 42.0, 96.0, 78.0))
    np.testing.assert_allclose(frames[0].face_weight, [np.tanh(0.02)], rtol=1e-12)
    res = solve_meshes(CFG, frames, mode=mode)
    assert res.converged
    assert np.abs(res.meshes[1] - GRID).max() > 1.0  # the corner face is corrected


@pytest.mark.filterwarnings("ignore:jaxwarp. the mesh solve did not reach")
@pytest.mark.parametrize("mode", ["full", "per_frame"])
def test_face_at_the_exact_centre(mode):
    # box (65, 42, 95, 78): centre (80, 60) = (W/2, H/2): r_k = 0, w_k = 0
    frames = _frames((0, 65.0, 42.0, 95.0, 78.0))
    assert frames[0].num_faces == 1 and frames[0].face_weight.tolist() == [0.0]
    res = solve_meshes(CFG, frames, mode=mode)
    assert res.converged and np.all(np.isfinite(res.error_px))
    assert np.abs(res.meshes[1] - GRID).max() > 1.0  # the corner face in frame 1 is corrected
