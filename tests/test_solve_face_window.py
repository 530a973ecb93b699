"""The face term's data kept in small windows gives the same operator, preconditioner and solve as
over the whole mesh."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, rows_bucket, stack_block
from jaxwarp.solve import SlotAssigner, face_rel, make_preconditioner, normal_mv
from jaxwarp.solve import BlockDriver, held_after
from jaxwarp.solve._core import _solve
from jaxwarp.solve._normal import _bucket_up, face_window

H, W, R, C, FOCAL = 120, 160, 13, 17, 70.0
CFG = make_config("default", height=H, width=W, rows=R, cols=C)
T, F = 4, 4  # three faces at most, so one slot stays empty


@pytest.fixture
def x64():
    with jax.enable_x64(True):
        yield


def _block(dtype):
    # a face moving along the top, one in the bottom-right corner (its window is moved in to fit
    # the mesh), one that appears in frame 2
    boxes = [[(0, 10.0 + 6 * t, 8.0, 30.0 + 6 * t, 30.0), (1, 140.0, 100.0, 160.0, 120.0)]
             + ([(2, 70.0, 60.0, 90.0, 82.0)] if t >= 2 else []) for t in range(T)]
    segs = np.array([[0.0, 60.0, 160.0, 62.0], [100.0, 0.0, 104.0, 120.0]])
    fds = [frame_data(CFG, FOCAL, boxes[t], None, segs) for t in range(T)]
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in fds]
    return stack_block(CFG, fds, slots, T, F, rows_bucket(fds), dtype=dtype)


def test_window_covers_every_region_and_is_small():
    b = _block(jnp.float32)
    wr, wc = face_window(b)
    assert wr < R and wc < C
    fw = np.asarray(b.fw)
    for t in range(T):
        for k in range(F):
            rows = np.nonzero(fw[t, k].any(axis=1))[0]
            cols = np.nonzero(fw[t, k].any(axis=0))[0]
            if rows.size:
                assert rows[-1] - rows[0] + 1 <= wr and cols[-1] - cols[0] + 1 <= wc
    g = face_rel(b, (wr, wc))
    # the windows hold all of the face weight
    np.testing.assert_allclose(np.asarray(g.fw).sum(axis=(2, 3)), fw.sum(axis=(2, 3)), rtol=1e-6)


def test_window_sizes_are_few():
    assert [_bucket_up(n, 49) for n in (1, 13, 14, 25, 26, 49, 60)] == [13, 13, 25, 25, 49, 49, 49]
    assert {_bucket_up(n, 65) for n in range(1, 66)} == {17, 33, 65}


def test_windowed_operator_and_preconditioner_match_the_whole_mesh(x64):
    b = _block(jnp.float64)
    full, win = face_rel(b), face_rel(b, face_window(b))
    rng = np.random.default_rng(3)
    y = (jnp.asarray(rng.normal(size=(T, R, C, 2))), jnp.asarray(rng.normal(size=(T, F, 4))))
    for a, c in zip(normal_mv(y, b, CFG, full), normal_mv(y, b, CFG, win)):
        np.testing.assert_allclose(np.asarray(c), np.asarray(a), rtol=1e-10, atol=1e-9)
    Mf, Mw = make_preconditioner(b, CFG, full), make_preconditioner(b, CFG, win)
    for a, c in zip(Mf(y), Mw(y)):
        np.testing.assert_allclose(np.asarray(c), np.asarray(a), rtol=1e-10, atol=1e-12)


def test_windowed_solve_matches_the_whole_mesh_solve():
    b = _block(jnp.float32)
    T_, F_ = b.fw.shape[:2]
    y0 = (jnp.zeros_like(b.dstereo), jnp.tile(jnp.array([1.0, 0, 0, 0]), (T_, F_, 1)))
    a = _solve(b, y0, held_after(b, CFG), cfg=CFG, window=None)
    c = _solve(b, y0, held_after(b, CFG), cfg=CFG, window=face_window(b))
    assert bool(a.ok) and bool(c.ok)
    assert float(jnp.abs(a.X).max()) > 1.0  # the faces are corrected
    np.testing.assert_allclose(np.asarray(c.X), np.asarray(a.X), atol=2 * CFG.tol_px)


def test_the_window_per_block_shape_only_grows():
    # a driver keeps the largest face window per block shape: a block of the same shape whose
    # faces are smaller reuses it (no recompile); another driver starts afresh
    b = _block(jnp.float32)
    key = (T, F, b.line_rows.shape[3])
    d = BlockDriver(CFG)
    big = d._window(b, key)
    small = b.__class__(**{**{f: getattr(b, f) for f in b.__dataclass_fields__},
                          "fw": b.fw.at[..., :, 3:].set(0.0).at[..., 3:, :].set(0.0)})
    assert face_window(small) < big
    assert d._window(small, key) == big
    assert BlockDriver(CFG)._window(small, key) == face_window(small)
