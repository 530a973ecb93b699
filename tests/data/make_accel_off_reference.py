"""Regenerate accel_off_meshes.npz: the meshes of a small clip in every temporal mode, both
presets, as the solver gave them before the second-difference term (`Config.accel`) existed.

Run it from a checkout of the commit before that term (07621d0):
    python tests/data/make_accel_off_reference.py tests/data/accel_off_meshes.npz
tests/test_solve_accel_off.py checks that accel = 0 still gives these meshes.
"""

import sys

import numpy as np

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.solve import MeshSolver, solve_meshes

H, W, FOCAL, N = 120, 160, 70.0, 12
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0], [60.0, 20.0, 60.0, 80.0]])


def clip(cfg):
    """A face walking toward the corner and back, 5 px a frame."""
    x = [30.0 - 5 * min(t, N - t) for t in range(N)]
    return [frame_data(cfg, FOCAL, [(0, 32.0 + x[t], 14.0, 62.0 + x[t], 50.0)], None, LINES)
            for t in range(N)]


# the default preset's weights when the reference was made (07621d0); the preset has moved since
WEIGHTS = {"default": dict(face=32.0, line=11585.2, coherence=22.627, temporal=181.02, accel=0.0,
                           anchor=0.0, tail=0),
           "paper": dict(accel=0.0)}


def meshes(preset: str) -> dict:
    cfg = make_config(preset, height=H, width=W, rows=7, cols=9, **WEIGHTS[preset])
    fds = clip(cfg)
    out = {"full": solve_meshes(cfg, fds, mode="full").meshes,
           "sequential": solve_meshes(cfg, fds, mode="sequential", lookahead=2).meshes,
           "window": solve_meshes(cfg, fds, mode="window", past=2, lookahead=1).meshes}
    s = MeshSolver(cfg, "full", n_frames=N, block=4)  # block Gauss-Seidel with a coarse step
    for fd in fds:
        s.push(fd)
    out["long_full"] = np.stack([e.mesh for e in s.finish()])
    return {f"{preset}_{k}": v for k, v in out.items()}


if __name__ == "__main__":
    np.savez(sys.argv[1], **meshes("default"), **meshes("paper"))
