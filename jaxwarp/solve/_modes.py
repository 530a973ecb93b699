"""`solve_meshes`: a whole clip's meshes at once, a loop over `MeshSolver`.

Every mode runs through `MeshSolver` (`_solver`), whose schedules (`_schedule`) solve their blocks
through one `BlockDriver` (`_driver`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from jaxtyping import Float

from .._config import Config
from ._schedule import Emitted
from ._solver import MODES, MeshSolver

__all__ = ["SolveResult", "solve_meshes", "collect"]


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
