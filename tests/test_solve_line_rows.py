"""The driver's line rows per quad (K): one value whatever the frames' lines, so that clips whose
busiest quad holds 1, 2, 4 or 8 pieces share one compiled solve (none without the line term)."""

import numpy as np

from jaxwarp import make_config
from jaxwarp.energy import frame_data, rows_bucket
from jaxwarp.energy._data import MAX_ROWS_PER_QUAD
from jaxwarp.solve import BlockDriver

CFG = make_config("paper", height=12, width=16, rows=3, cols=3)  # four quads, 8 x 6 px


def _frames():
    # busiest quad: 0, 1, 2 and 3 pieces
    segments = (np.zeros((0, 4)), [[4.0, 3.0, 12.0, 9.0]],
                [[1.0, 1.0, 7.0, 5.0], [1.0, 5.0, 7.0, 1.0]],
                [[1.0, 1.0 + 0.5 * i, 7.0, 1.2 + 0.5 * i] for i in range(3)])
    return [frame_data(CFG, 20.0, [], None, np.array(s, dtype=np.float64).reshape(-1, 4))
            for s in segments]


def test_one_k_for_every_clip():
    fds = _frames()
    assert [rows_bucket([fd]) for fd in fds] == [1, 1, 2, 4]  # what each alone would need
    for fd in fds:
        assert BlockDriver(CFG).sizes([fd], [{}])[1] == MAX_ROWS_PER_QUAD == 8


def test_no_lines_one_row():
    fd = _frames()[3]
    assert BlockDriver(CFG, lines=False).sizes([fd], [{}])[1] == 1


def test_the_solve_does_not_depend_on_k():
    # two faces and three lines at about 110 degrees (the clip of
    # tests/test_solve_direct_reference.py): padded to K = 8 line rows per quad, the solve gives
    # the mesh of the K the frames need
    from jaxwarp.energy import stack_block
    from jaxwarp.solve import SlotAssigner, identity_start, solve_block

    H, W, focal = 120, 160, 70.0
    cfg = make_config("default", height=H, width=W, rows=7, cols=9, normalise=False)
    boxes = [[(0, 12.0, 14.0, 42.0, 50.0), (1, 112.0, 60.0, 140.0, 92.0)],
             [(0, 15.0, 14.0, 45.0, 50.0), (1, 110.0, 61.0, 138.0, 93.0)]]
    lines = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0],
                      [60.0, 20.0, 60.0, 80.0]])
    fds = [frame_data(cfg, focal + 2 * t, boxes[t], None, lines) for t in range(2)]
    sa = SlotAssigner()
    slots = [sa.assign(fd.face_ids.tolist()) for fd in fds]
    out = []
    for K in (rows_bucket(fds), MAX_ROWS_PER_QUAD):
        block = stack_block(cfg, fds, slots, 2, 2, K)
        out.append(np.asarray(solve_block(block, identity_start(block), cfg).X))
    assert rows_bucket(fds) < MAX_ROWS_PER_QUAD
    assert np.abs(out[0]).max() > 1.0  # the faces move the mesh
    np.testing.assert_allclose(out[1], out[0], atol=1e-3)
