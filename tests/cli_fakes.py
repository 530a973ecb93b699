"""A stand-in for the core API and perception, for the CLI and video tests.

It follows the documented interface (`make_config`, `frame_data`, `compact_frame`,
`solve_meshes`, `full_segments`, `StreamingSolver`, `render.render_frame`,
`perception.Perception`) with trivially checkable
behaviour: every mesh is the uniform grid shifted right by `SHIFT` px (frame i: `SHIFT` plus
`WOBBLE` on odd frames), and rendering rolls the frame by the mean x shift of the mesh. So an
output frame tells which mesh (and which --strength) it was rendered with.
"""

from __future__ import annotations

import sys
import types
from dataclasses import dataclass

import numpy as np

from jaxwarp.projection import uniform_grid

SHIFT = 6.0
WOBBLE = 0.0
BOX = (0, 10.0, 8.0, 30.0, 28.0)  # (track_id, x0, y0, x1, y1)


@dataclass(frozen=True)
class FakeConfig:
    height: int
    width: int
    rows: int = 5
    cols: int = 7


def make_config(preset="default", *, height, width, **overrides):
    if preset not in ("default", "paper"):
        raise ValueError(f"unknown preset {preset!r}")
    return FakeConfig(height=height, width=width, **overrides)


def frame_data(cfg, focal, faces, mask, lines):
    return {"focal": float(focal), "faces": list(faces or []),
            "n_lines": 0 if lines is None else len(lines)}


def _mesh(cfg, i):
    g = uniform_grid(cfg.height, cfg.width, cfg.rows, cfg.cols)
    m = g.copy()
    m[..., 0] += SHIFT + (WOBBLE if i % 2 else 0.0)
    return m


@dataclass
class Solution:
    meshes: np.ndarray
    converged: bool
    similarity: dict


def solve_meshes(cfg, fds, mode="full", past=8, lookahead=8):
    n = len(fds)
    sim = {0: np.tile(np.array([1.0, 0.0, SHIFT, 0.0]), (n, 1))}
    return Solution(np.stack([_mesh(cfg, i) for i in range(n)]), True, sim)


SEGMENT = 4  # full_segments emits the meshes this many frames at a time


def compact_frame(cfg, focal, faces, mask, lines):
    return frame_data(cfg, focal, faces, mask, lines)


def full_segments(cfg, fds):
    n = len(fds)
    for s in range(0, n, SEGMENT):
        m = min(SEGMENT, n - s)
        yield types.SimpleNamespace(
            start=s, meshes=np.stack([_mesh(cfg, i) for i in range(s, s + m)]), converged=True,
            similarity={0: np.tile(np.array([1.0, 0.0, SHIFT, 0.0]), (m, 1))},
            error_px=np.zeros(m))


class StreamingSolver:
    runs: list = []  # the frames of each emitted run, across instances (for the stride test)

    def __init__(self, cfg, mode="window", past=8, lookahead=8, stride=1):
        if mode not in ("window", "sequential", "per_frame"):
            raise ValueError(f"bad mode {mode!r}")
        self.cfg = cfg
        self.delay = 0 if mode == "per_frame" else int(lookahead)
        self.stride = int(stride)
        self.n = 0
        self.out = 0

    def push(self, fd):
        self.n += 1
        res = []
        while self.out + self.delay < self.n:  # like the real one: runs of `stride` frames
            run = range(self.out, min(self.out + self.stride, self.n))
            res.extend((i, _mesh(self.cfg, i)) for i in run)
            StreamingSolver.runs.append(list(run))
            self.out = run[-1] + 1
        return res

    def finish(self):
        res = [(i, _mesh(self.cfg, i)) for i in range(self.out, self.n)]
        self.out = self.n
        return res


def render_frame(frame, mesh):
    m = np.asarray(mesh)
    rows, cols = m.shape[:2]
    h, w = frame.shape[:2]
    g = uniform_grid(h, w, rows, cols)
    dx = float(np.mean(m[..., 0] - g[..., 0]))
    return np.roll(frame, int(round(dx)), axis=1)


@dataclass
class Obs:
    faces: list
    mask: np.ndarray
    lines: np.ndarray


class Perception:
    def process(self, frame):
        h, w = frame.shape[:2]
        mask = np.zeros((h, w), bool)
        _, x0, y0, x1, y1 = BOX
        mask[int(y0):int(y1), int(x0):int(x1)] = True
        return Obs([BOX], mask, np.array([[2.0, h - 4.0, w - 2.0, h - 4.0]]))


def correct_video(frames, focal, *, faces=None, masks=None, lines=None, mode="full", past=8,
                  lookahead=8, preset="default", **overrides):
    frames = np.asarray(frames)
    n, h, w = frames.shape[:3]
    cfg = make_config(preset, height=h, width=w)
    sol = solve_meshes(cfg, [None] * n)
    out = np.stack([render_frame(f, m) for f, m in zip(frames, sol.meshes)])
    return types.SimpleNamespace(frames=out, meshes=sol.meshes, converged=True,
                                 grid=uniform_grid(h, w, cfg.rows, cfg.cols),
                                 similarity=sol.similarity)


def install(monkeypatch=None):
    """Put the fakes into `jaxwarp`, `jaxwarp.render` and `jaxwarp.perception`."""
    import jaxwarp

    try:
        import jaxwarp.render as render
    except Exception:  # the real renderer is not needed by these fakes
        render = types.ModuleType("jaxwarp.render")
        sys.modules["jaxwarp.render"] = render
        jaxwarp.render = render

    perception = types.ModuleType("jaxwarp.perception")
    perception.Perception = Perception
    setters = [(jaxwarp, "make_config", make_config), (jaxwarp, "frame_data", frame_data),
               (jaxwarp, "compact_frame", compact_frame), (jaxwarp, "solve_meshes", solve_meshes),
               (jaxwarp, "full_segments", full_segments),
               (jaxwarp, "StreamingSolver", StreamingSolver),
               (jaxwarp, "correct_video", correct_video),
               (render, "render_frame", render_frame), (jaxwarp, "perception", perception)]
    for obj, name, val in setters:
        if monkeypatch is not None:
            monkeypatch.setattr(obj, name, val, raising=False)
        else:
            setattr(obj, name, val)
    if monkeypatch is not None:
        monkeypatch.setitem(sys.modules, "jaxwarp.perception", perception)
    else:
        sys.modules["jaxwarp.perception"] = perception
