"""With no faces the energy's optimum is the identity mesh, in every mode, lines or not."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.projection import uniform_grid
from jaxwarp.solve import MODES, solve_meshes

# the solver tests' common clip: 160 x 120 px, a 7 x 9 mesh, 6 frames (full: T = 8, window with
# P = K = 1: T = 3, sequential with K = 0: T = 1), so that the compiled shapes are shared
H, W, FOCAL, N = 120, 160, 70.0, 6
CFG = make_config("default", height=H, width=W, rows=7, cols=9)
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0], [60.0, 20.0, 60.0, 80.0]])
OPTIONS = {"full": {}, "per_frame": {}, "window": dict(past=1, lookahead=1),
           "sequential": dict(lookahead=0)}


@pytest.mark.parametrize("mode", MODES)
def test_no_faces_gives_the_identity(mode):
    # lines everywhere, the stereographic target differs from the grid, and focal changes (zoom):
    # without a face term nothing pulls the mesh off the grid
    frames = [frame_data(CFG, FOCAL + 5 * n, [], None, LINES) for n in range(N)]
    assert all(fd.num_pieces > 0 for fd in frames)
    res = solve_meshes(CFG, frames, mode=mode, **OPTIONS[mode])
    grid = uniform_grid(H, W, 7, 9)
    assert res.meshes.shape == (N, 7, 9, 2)
    np.testing.assert_array_equal(res.grid, grid)
    err = np.abs(res.meshes - grid).max()
    assert err <= 0.01  # px
    assert err <= 1e-6  # and really: the right-hand side is exactly 0
    assert res.converged and res.similarity == {}


def test_faces_dropped_for_size_leave_the_identity():
    # a face box too small for 3 region vertices (cells are 20 x 20 px) is no face at all
    frames = [frame_data(CFG, FOCAL, [(0, 20.0, 20.0, 24.0, 24.0)], None, LINES)]
    assert frames[0].num_faces == 0
    res = solve_meshes(CFG, frames, mode="full")
    assert np.abs(res.meshes - res.grid).max() <= 1e-6
