"""A window holds its P past frames at the meshes it emitted: it never moves a frame the viewer
has seen, and a longer past cannot add wobble."""

import numpy as np
import pytest

from jaxwarp import make_config, metrics
from jaxwarp.energy import frame_data
from jaxwarp.solve import BlockDriver, Held, MeshSolver, SlotAssigner, solve_meshes
from jaxwarp.solve._gaps import MAX_GAP

H, W, FOCAL, N = 120, 160, 70.0, 10
CFG = make_config("default", height=H, width=W, rows=7, cols=9)
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0]])


def _clip():
    # a face walking toward the corner and back, 5 px a frame
    x = [30.0 - 5 * min(t, N - t) for t in range(N)]
    return [frame_data(CFG, FOCAL, [(0, 12.0 + x[t] + 20, 14.0, 42.0 + x[t] + 20, 50.0)], None,
                       LINES) for t in range(N)]


def test_the_past_is_the_emitted_meshes():
    # frame n is the first frame of the minimiser over frames n .. n + K with frames n - 1 and
    # n - 2 held at the meshes already emitted for them (n - 2 for the default preset's
    # second-difference term): whatever P is, the window solves no past frame again (without
    # the streaming tail here: tests/test_solve_tail.py checks the blocks with it)
    frames, K, cfg = _clip(), 2, CFG.replace(tail=0)
    out = []
    s = MeshSolver(cfg, "window", past=4, lookahead=K)
    for fd in frames:
        out += s.push(fd)
    out += list(s.finish())
    a = SlotAssigner(reserve=MAX_GAP)
    slots = [a.assign(fd.face_ids.tolist()) for fd in frames]
    d = BlockDriver(cfg)
    for n in range(1, N):
        held = Held(out[n - 1].mesh - s.grid, out[n - 1].theta, slots[n - 1])
        held2 = Held(out[n - 2].mesh - s.grid, out[n - 2].theta, slots[n - 2]) if n > 1 else None
        hi = min(N, n + K + 1)
        ref = d.solve(frames[n:hi], slots[n:hi], T=K + 1, before=held, before2=held2)
        np.testing.assert_allclose(out[n].mesh - s.grid, ref.X[0], atol=2 * cfg.tol_px)


@pytest.mark.parametrize("K", [1, 2])
def test_a_longer_past_gives_no_more_wobble(K):
    frames = _clip()
    runs = {P: solve_meshes(CFG, frames, mode="window", past=P, lookahead=K).meshes
            for P in (0, 1, 3, 6)}
    wobble = {P: metrics.wobble(m)["p99"] for P, m in runs.items()}
    moved = np.abs(runs[0] - runs[0][0]).max()
    assert moved > 0.3  # the walking face really moves the mesh
    for a, b in ((0, 1), (1, 3), (3, 6)):
        assert wobble[b] <= wobble[a] + 1e-6, wobble
    # only frames n - 1 and n - 2 of the past enter the energy (n - 2 through the second-difference
    # term): the window is sequential K, whatever P
    seq = solve_meshes(CFG, frames, mode="sequential", lookahead=K).meshes
    for P, m in runs.items():
        np.testing.assert_allclose(m, seq, atol=1e-6)
