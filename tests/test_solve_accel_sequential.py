"""Sequential mode with the second-difference term (`Config.accel`): each block holds the last
two emitted frames, n - 1 and n - 2, and the term lowers the wobble (the second difference of the
emitted meshes) that nothing else ties across the emitted frame."""

import numpy as np

from jaxwarp import make_config, metrics
from jaxwarp.energy import frame_data
from jaxwarp.solve import BlockDriver, Held, MeshSolver, SlotAssigner, solve_meshes
from jaxwarp.solve._gaps import MAX_GAP

H, W, FOCAL, N, K = 120, 160, 70.0, 12, 2
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0], [60.0, 20.0, 60.0, 80.0]])
CFG = make_config("paper", height=H, width=W, rows=7, cols=9)


def _clip(cfg):
    # a face walking toward the corner and back, 5 px a frame
    x = [30.0 - 5 * min(t, N - t) for t in range(N)]
    return [frame_data(cfg, FOCAL, [(0, 32.0 + x[t], 14.0, 62.0 + x[t], 50.0)], None, LINES)
            for t in range(N)]


def test_lower_wobble_with_accel():
    wobble = {}
    for accel in (0.0, 64.0):
        cfg = CFG.replace(accel=accel)
        res = solve_meshes(cfg, _clip(cfg), mode="sequential", lookahead=K)
        assert res.converged
        wobble[accel] = metrics.wobble(res.meshes)["p99"]
    assert wobble[64.0] < 0.6 * wobble[0.0], wobble  # 0.063 against 0.180 px when written


def test_the_two_emitted_frames_are_held():
    # frame n is the first frame of the minimiser over n .. n + K with frames n - 1 and n - 2
    # held at the meshes already emitted for them
    cfg = CFG.replace(accel=64.0)
    frames = _clip(cfg)
    s = MeshSolver(cfg, "sequential", lookahead=K)
    out = []
    for fd in frames:
        out += s.push(fd)
    out += list(s.finish())
    a = SlotAssigner(reserve=MAX_GAP)
    slots = [a.assign(fd.face_ids.tolist()) for fd in frames]
    held = lambda m: Held(out[m].mesh - s.grid, out[m].theta, slots[m])  # noqa: E731
    d = BlockDriver(cfg)
    for n in range(1, N):
        hi = min(N, n + K + 1)
        ref = d.solve(frames[n:hi], slots[n:hi], T=K + 1, before=held(n - 1),
                      before2=held(n - 2) if n >= 2 else None)
        np.testing.assert_allclose(out[n].mesh - s.grid, ref.X[0], atol=2 * cfg.tol_px)
