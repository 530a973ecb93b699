"""The exact border (Config.border = "exact"): with a face pulling at a corner, the border
vertices' normal coordinates stay exactly on the frame border, where the soft border lets them go."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, stack_block
from jaxwarp.energy._data import MAX_ROWS_PER_QUAD
from jaxwarp.solve import SlotAssigner, identity_start, solve_block

H, W, FOCAL = 120, 160, 60.0
T, F = 2, 2
BOX = (0, 1.0, 1.0, 50.0, 56.0)  # a face in the top-left corner, where the distortion is largest


def _solve(border, preconditioner):
    cfg = make_config("default", height=H, width=W, rows=13, cols=17, border=border,
                      preconditioner=preconditioner)
    fds = [frame_data(cfg, FOCAL, [BOX], np.ones((H, W), bool), None) for _ in range(T)]
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in fds]
    block = stack_block(cfg, fds, slots, T, F, MAX_ROWS_PER_QUAD)  # the driver's K
    sol = solve_block(block, identity_start(block), cfg)
    assert bool(sol.ok)
    return np.asarray(sol.X)


def _border_normal(X):
    """The normal coordinates of the border: x of the left and right columns, y of the top and
    bottom rows, (T, 2, ...) each."""
    return (np.stack([X[:, :, 0, 0], X[:, :, -1, 0]], 1), np.stack([X[:, 0, :, 1], X[:, -1, :, 1]], 1))


@pytest.mark.parametrize("preconditioner", ["mg", "h0"])
def test_exact_border_is_exactly_on_the_frame_border(preconditioner):
    X = _solve("exact", preconditioner)
    assert np.abs(X).max() > 1.0  # the face really moves the mesh
    lr, tb = _border_normal(X)
    assert np.all(lr == 0.0) and np.all(tb == 0.0)  # 0.0 px, not 1e-3
    # tangential sliding stays free: the corner region's border vertices move along the border
    assert np.abs(X[:, :, 0, 1]).max() > 1e-2 and np.abs(X[:, 0, :, 0]).max() > 1e-2


def test_soft_border_lets_the_face_pull_the_border():
    lr, tb = _border_normal(_solve("soft", "mg"))
    assert max(np.abs(lr).max(), np.abs(tb).max()) > 1e-3


def test_bad_border_is_an_error_that_names_it():
    with pytest.raises(ValueError, match="border"):
        _solve("hard", "mg")
