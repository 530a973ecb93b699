"""`solve_meshes`, and the wrappers kept for the callers of the previous API.

Every mode runs through `MeshSolver` (`_solver`), whose schedules (`_schedule`) solve their blocks
through one `BlockDriver` (`_driver`). `solve_meshes` is a loop over a `MeshSolver`.
`StreamingSolver` and `full_segments` are thin wrappers over it, kept while the command line
still calls them; new code uses `MeshSolver`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Iterator, Sequence

import numpy as np
from jaxtyping import Float

from .._config import Config
from ._schedule import FULL_BLOCK, FULL_CYCLES, Emitted
from ._solver import MODES, MeshSolver

__all__ = ["SolveResult", "StreamingSolver", "solve_meshes", "Segment", "full_segments",
           "FULL_SEGMENT", "FULL_MARGIN", "collect"]

FULL_SEGMENT = FULL_BLOCK // 2  # frames per `Segment` that `full_segments` yields
FULL_MARGIN = FULL_BLOCK - FULL_SEGMENT  # (the previous API's lookahead; block = both together)


@dataclass
class SolveResult:
    """Meshes (N, R, C, 2) (output positions of the grid's vertices), similarities per track in
    the paper's convention (a, b, t_x, t_y) of Eq. face_affine, NaN where the face is absent, the
    estimated vertex error in px per frame and whether every solve met its tolerance."""

    meshes: Float[np.ndarray, "N R C 2"]
    grid: Float[np.ndarray, "R C 2"]
    similarity: dict
    error_px: Float[np.ndarray, " N"]
    converged: bool
    slots: list = field(default_factory=list)
    iterations: np.ndarray | None = None  # (N,) CG steps of the solve behind each frame
    strength: np.ndarray | None = None  # (N,) 1, or < 1 where a fold was prevented


def _report(ok: bool, err: float):
    if not ok:
        warnings.warn(
            f"jaxwarp: the mesh solve did not reach its tolerance (estimated vertex error "
            f"{err:.3g} px); raise max_iters or check the input", RuntimeWarning, stacklevel=3)


def collect(emitted: Sequence[Emitted], grid: np.ndarray) -> SolveResult:
    """One `SolveResult` from a clip's `Emitted` frames (in order, from index 0)."""
    n = len(emitted)
    sim: dict[int, np.ndarray] = {}
    for i, e in enumerate(emitted):
        if e.index != i:
            raise ValueError(f"emitted frames out of order: {e.index} at position {i}")
        for tid, row in e.similarity.items():
            if tid not in sim:
                sim[tid] = np.full((n, 4), np.nan)
            sim[tid][i] = row
    errs = np.array([e.error_px for e in emitted])
    ok = all(e.converged for e in emitted)
    _report(ok, float(errs.max()) if n else 0.0)
    return SolveResult(
        meshes=np.stack([e.mesh for e in emitted]), grid=grid, similarity=sim, error_px=errs,
        converged=ok, slots=[dict(e.slots) for e in emitted],
        iterations=np.array([e.iterations for e in emitted]),
        strength=np.array([e.strength for e in emitted]))


def solve_meshes(cfg: Config, frames: Sequence, mode: str = "full", past: int = 8,
                 lookahead: int = 8, *, stride: int = 1) -> SolveResult:
    """Solve the meshes of a video given its per-frame data (`FrameData` or `CompactFrame`), in
    one of `MODES`: a loop over a `MeshSolver` (see there; `stride` as there)."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if len(frames) == 0:
        raise ValueError("no frames to solve")
    s = MeshSolver(cfg, mode=mode, past=past, lookahead=lookahead, stride=stride,
                   n_frames=len(frames))
    out: list[Emitted] = []
    for fd in frames:
        out.extend(s.push(fd))
    out.extend(s.finish())
    return collect(out, s.grid)


class StreamingSolver:
    """Window, sequential and per-frame modes, one frame in at a time: a thin wrapper over
    `MeshSolver`, kept for the command line of the previous API (use `MeshSolver`).

    `push(fd)` returns the (index, mesh) pairs that can be emitted: frame n comes out once frame
    n + lookahead has arrived. `finish()` emits the rest. `keep_meshes=True` keeps every frame's
    `Emitted` for `result()`; without it nothing grows with the stream's length.
    """

    def __init__(self, cfg: Config, mode: str = "window", past: int = 8, lookahead: int = 8,
                 *, keep_meshes: bool = False, stride: int = 1):
        if mode not in ("window", "sequential", "per_frame"):
            raise ValueError(f"streaming mode must be window, sequential or per_frame, got {mode!r}")
        self.solver = MeshSolver(cfg, mode=mode, past=past, lookahead=lookahead, stride=stride)
        self.cfg, self.mode = cfg, mode
        self.past, self.lookahead, self.stride = self.solver.past, self.solver.lookahead, \
            self.solver.stride
        self._keep = keep_meshes
        self.emitted: list[Emitted] = []  # with keep_meshes: every frame's

    def _take(self, out) -> list[tuple[int, np.ndarray]]:
        out = list(out)
        if self._keep:
            self.emitted.extend(out)
        return [(e.index, e.mesh) for e in out]

    def push(self, fd) -> list[tuple[int, np.ndarray]]:
        return self._take(self.solver.push(fd))

    def finish(self) -> list[tuple[int, np.ndarray]]:
        return self._take(self.solver.finish())

    @property
    def converged(self) -> bool:
        return self.solver.stats.converged

    @property
    def max_error_px(self) -> float:
        return self.solver.stats.max_error_px

    def result(self, frames=None) -> SolveResult:
        """The whole result, after `finish()`; needs `keep_meshes=True`."""
        if not self._keep:
            raise RuntimeError("StreamingSolver(keep_meshes=False) does not keep the meshes")
        return collect(self.emitted, self.solver.grid)


@dataclass
class Segment:
    """Frames start .. start + n - 1 of a full-mode solve (`full_segments`).

    Attributes:
        meshes: (n, R, C, 2) output positions of the grid's vertices.
        slots: n dicts track_id -> slot.
        similarity: track_id -> (n, 4) in the paper's convention, NaN where the face is absent.
        error_px: (n,) the estimated vertex error of the solve behind each frame.
        converged: whether those solves met their tolerance.
    """

    start: int
    meshes: np.ndarray
    slots: list
    similarity: dict
    error_px: np.ndarray
    converged: bool


def full_segments(cfg: Config, frames: Sequence, segment: int | None = None,
                  margin: int | None = None, *, cycles: int = FULL_CYCLES) -> Iterator[Segment]:
    """Full mode over `frames` (`FrameData` or `CompactFrame`), `segment` frames at a time (a
    thin wrapper over `MeshSolver(mode="full")`, kept for the command line of the previous API).

    Blocks are segment + margin frames long (default `FULL_BLOCK`); a clip up to that long is
    one block, a longer one by block Gauss-Seidel with a coarse correction in time (`_schedule`).
    """
    segment = FULL_SEGMENT if segment is None else int(segment)
    margin = FULL_MARGIN if margin is None else int(margin)
    if segment < 1 or margin < 0:
        raise ValueError(f"segment must be >= 1 and margin >= 0, got {segment}, {margin}")
    n = len(frames)
    if n == 0:
        raise ValueError("no frames to solve")
    s = MeshSolver(cfg, mode="full", n_frames=n, block=max(2, segment + margin), cycles=cycles)
    for i in range(n):
        s.push(frames[i])
    chunk: list[Emitted] = []
    for e in s.finish():
        chunk.append(e)
        if len(chunk) == segment or e.index == n - 1:
            res = collect_segment(chunk)
            chunk = []
            yield res


def collect_segment(chunk: list[Emitted]) -> Segment:
    m = len(chunk)
    sim: dict[int, np.ndarray] = {}
    for j, e in enumerate(chunk):
        for tid, row in e.similarity.items():
            sim.setdefault(tid, np.full((m, 4), np.nan))[j] = row
    return Segment(start=chunk[0].index, meshes=np.stack([e.mesh for e in chunk]),
                   slots=[dict(e.slots) for e in chunk], similarity=sim,
                   error_px=np.array([e.error_px for e in chunk]),
                   converged=all(e.converged for e in chunk))
