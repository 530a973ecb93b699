"""A streaming MeshSolver holds a bounded state: nothing grows with the stream.

A camera pipeline runs the solver for hours; every per-frame container it keeps must stay about
past + lookahead + tail + 1 frames long (the warm starts hold the predicted tail, `Config.tail`).
"""

import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.solve import MeshSolver

H, W, FOCAL = 120, 160, 70.0
CFG = make_config("default", height=H, width=W, rows=7, cols=9)
N = 24


def _frame(t):
    # a face that walks right and back, a second one every other 6 frames: new track ids
    faces = [(0, 12.0 + 3 * (t % 8), 14.0, 42.0 + 3 * (t % 8), 50.0)]
    if (t // 6) % 2:
        faces.append((1 + t // 6, 100.0, 60.0, 130.0, 92.0))
    return frame_data(CFG, FOCAL, faces, None, None)


def _sizes(st):
    """Every list and dict on the solver and the objects it holds (the MeshSolver, its frame
    store, slot assigner, schedule and block driver)."""
    out = {}
    objs = {"solver": st, "store": st._store, "assigner": st._store.assigner,
            "schedule": st._schedule, "driver": st._driver}
    for name, obj in objs.items():
        out.update({f"{name}.{k}": len(v) for k, v in vars(obj).items()
                    if isinstance(v, (list, dict))})
    return out


@pytest.mark.parametrize("mode, past, lookahead", [("window", 2, 2), ("sequential", 0, 3)])
def test_state_stays_bounded(mode, past, lookahead):
    st = MeshSolver(CFG, mode=mode, past=past, lookahead=lookahead)
    bound = past + lookahead + CFG.tail + 2
    emitted = []
    for t in range(N):
        emitted += [e.index for e in st.push(_frame(t))]
        grown = {k: n for k, n in _sizes(st).items() if n > bound}
        assert not grown, f"after {t + 1} frames these grew past {bound}: {grown}"
    emitted += [e.index for e in st.finish()]
    assert emitted == list(range(N))
    assert st.stats.converged and 0.0 <= st.stats.max_error_px < 0.01
