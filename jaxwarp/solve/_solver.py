"""`MeshSolver`: the one streaming object behind every mode.

    s = MeshSolver(cfg, mode="sequential", lookahead=8)
    for fd in frames:                  # FrameData or CompactFrame, in order
        for e in s.push(fd): ...       # Emitted(index, mesh, similarity, error_px, ...)
    for e in s.finish(): ...           # the rest, in order

Streaming modes emit frame n once frame n + lookahead has arrived; full mode emits nothing until
`finish()`, which then yields lazily, block by block, so that a caller can render as it goes.
"""

from __future__ import annotations

import math
import threading
import warnings
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from .._config import Config
from ..energy import FrameData, frame_data
from ..projection import uniform_grid
from ._cache import enable_compilation_cache
from ._driver import BlockDriver, SlotAssigner, time_bucket
from ._frames import FrameStore
from ._gaps import HOLD, MAX_GAP
from ._schedule import (FULL_BLOCK, FULL_CYCLES, FULL_OVERLAP, FULL_WINDOW, Emitted,
                        FullSchedule, StreamSchedule, stream_length)

__all__ = ["MeshSolver", "SolverStats", "MODES", "check_stride", "check_window"]

MODES = ("full", "window", "sequential", "per_frame")


def check_stride(stride, mode: str, lookahead: int) -> int:
    """The frames one streaming solve emits: 1 to lookahead + 1 in window and sequential modes,
    1 in the others (they emit as they solve). Raises ValueError otherwise."""
    hi = int(lookahead) + 1 if mode in ("window", "sequential") else 1
    if isinstance(stride, bool) or not isinstance(stride, (int, float, np.integer, np.floating)) \
            or not math.isfinite(stride) or int(stride) != stride or not 1 <= stride <= hi:
        raise ValueError(f"stride must be an integer from 1 to {hi} (lookahead + 1 in window and "
                         f"sequential modes, 1 otherwise), got {stride!r} in mode {mode}")
    return int(stride)


def _count(name: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
            or not math.isfinite(v) or int(v) != v or v < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
    return int(v)


def check_window(mode: str, past, lookahead, n_frames=None) -> tuple[int, int]:
    """(past, lookahead) as the mode uses them: integers >= 0 (a ValueError names the bad one),
    0 where the mode has none, and clamped to the clip (n_frames - 1) with a warning."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    past, lookahead = _count("past", past), _count("lookahead", lookahead)
    if mode in ("sequential", "per_frame", "full"):
        past = 0
    if mode in ("per_frame", "full"):
        lookahead = 0
    if n_frames is not None:
        n = _count("n_frames", n_frames)
        for name, v in (("past", past), ("lookahead", lookahead)):
            if v > max(n - 1, 0):
                warnings.warn(f"jaxwarp: {name}={v} is longer than the clip ({n} frames); it is "
                              f"clamped to {max(n - 1, 0)}", UserWarning, stacklevel=3)
        past, lookahead = min(past, max(n - 1, 0)), min(lookahead, max(n - 1, 0))
    return past, lookahead


@dataclass(frozen=True)
class SolverStats:
    """What a `MeshSolver` has done so far.

    Attributes:
        frames_in, frames_out: frames pushed and emitted.
        solves: block solves; iterations: their CG steps together.
        max_error_px: the largest estimated vertex error of any emitted frame, px.
        converged: whether every solve met its tolerance.
        compiles: solve variants this solver compiled (or loaded from the compilation cache).
        folds: frames whose correction was changed so as not to fold the mesh (`prevent_folds`).
        sweep_change, coarse_change: full mode on a long clip, per sweep (per coarse step) the
            largest vertex change it made, px.
    """

    frames_in: int
    frames_out: int
    solves: int
    iterations: int
    max_error_px: float
    converged: bool
    compiles: int
    folds: int
    sweep_change: tuple
    coarse_change: tuple

    @property
    def iterations_per_solve(self) -> float:
        return self.iterations / max(self.solves, 1)


class MeshSolver:
    """The meshes of a video, one frame in at a time, in any of `MODES`.

    Args:
        cfg: the resolved `Config`.
        mode: "full" (the whole clip jointly), "window" (P past, K lookahead frames),
            "sequential" (the frame before held, K lookahead frames) or "per_frame".
        past, lookahead: the window's P and K (sequential uses K only; see `_schedule`).
        stride: window and sequential modes: frames emitted per solve (1 to lookahead + 1).
        n_frames: the clip's length if known: past and lookahead beyond it are clamped to it,
            with a warning.
        fill_gaps: fill the gaps in face tracks (`jaxwarp.solve._gaps`); default on, except in
            per_frame mode (Shih et al.'s frames are independent).
        max_gap, hold: the longest gap filled, and in the streaming modes the frames a gap whose
            end is not known yet holds its face (fading).
        block, cycles, window, overlap: full mode on clips longer than `block` frames: the block
            length, the most coarse-correction + Gauss-Seidel cycles, and the windows a clip
            longer than `window` frames is solved in, each `overlap` frames past those it
            emits (see `_schedule`).
        cache: use the persistent compilation cache (`enable_compilation_cache`).
    """

    def __init__(self, cfg: Config, mode: str = "full", past: int = 8, lookahead: int = 8,
                 stride: int = 1, n_frames: int | None = None, *, fill_gaps: bool | None = None,
                 max_gap: int = MAX_GAP, hold: int = HOLD, block: int = FULL_BLOCK,
                 cycles: int = FULL_CYCLES, window: int = FULL_WINDOW,
                 overlap: int = FULL_OVERLAP, cache: bool = True):
        if not isinstance(cfg, Config):
            raise TypeError(f"cfg must be a jaxwarp.Config (make_config), got "
                            f"{type(cfg).__name__}")
        past, lookahead = check_window(mode, past, lookahead, n_frames)
        self.stride = check_stride(stride, mode, lookahead)
        self.cfg, self.mode, self.past, self.lookahead = cfg, mode, past, lookahead
        self.n_frames = n_frames
        max_gap, hold = _count("max_gap", max_gap), _count("hold", hold)
        block, cycles = _count("block", block), _count("cycles", cycles)
        window, overlap = _count("window", window), _count("overlap", overlap)
        if cycles < 1 or not 0 <= overlap < window:
            raise ValueError(f"full mode needs cycles >= 1 and 0 <= overlap < window, got "
                             f"cycles={cycles}, window={window}, overlap={overlap}")
        if block < 2:
            raise ValueError(f"block must be >= 2 frames, got {block}")
        if cache:
            enable_compilation_cache()
        self.fill_gaps = (mode != "per_frame") if fill_gaps is None else bool(fill_gaps)
        temporal = mode != "per_frame"
        self.grid = uniform_grid(cfg.height, cfg.width, cfg.rows, cfg.cols)
        # full mode knows every frame: a face that is gone is gone (no holding)
        self._store = FrameStore(cfg, compact=mode == "full", fill=self.fill_gaps,
                                 max_gap=max_gap, hold=0 if mode == "full" else hold)
        self._driver = BlockDriver(cfg, temporal=temporal, lines=temporal)
        if mode == "full":
            self._schedule = FullSchedule(cfg, self.grid, self._store, self._driver,
                                          block=block, cycles=cycles, window=window,
                                          overlap=overlap)
        else:
            self._schedule = StreamSchedule(cfg, self.grid, self._store, self._driver,
                                            past=past, lookahead=lookahead, stride=self.stride)
        self._out = 0
        self._max_err = 0.0
        self._finished = False
        self._lock = threading.Lock()  # a pre-compile in the background and the solves

    # -- the stream --------------------------------------------------------------------------

    def push(self, frame) -> list[Emitted]:
        """Add the next frame (`FrameData` or `CompactFrame`); the frames that can be emitted
        now, in order (full mode: none)."""
        if self._finished:
            raise RuntimeError("push() after finish(): make a new MeshSolver for a new clip")
        self._store.add(frame)
        if not self._schedule.has_ready():  # nothing to solve: no wait for a precompile
            return []
        with self._lock:
            return self._note(self._schedule.ready())

    def finish(self) -> Iterator[Emitted]:
        """The frames not emitted yet, in order: a generator that solves as it is consumed
        (full mode: block by block)."""
        if self._finished:
            raise RuntimeError("finish() was called before: a MeshSolver solves one clip")
        self._finished = True
        if self._store.received == 0:
            raise ValueError("no frames to solve")
        return self._rest()

    def _rest(self) -> Iterator[Emitted]:
        it = self._schedule.rest()
        while True:
            with self._lock:
                e = next(it, None)
            if e is None:
                return
            yield self._note([e])[0]

    def _note(self, out: list[Emitted]) -> list[Emitted]:
        self._out += len(out)
        for e in out:
            self._max_err = max(self._max_err, e.error_px)
        return out

    @property
    def stats(self) -> SolverStats:
        d = self._driver
        return SolverStats(
            frames_in=self._store.received, frames_out=self._out, solves=d.solves,
            iterations=d.iterations, max_error_px=self._max_err, converged=d.converged,
            compiles=d.compiles, folds=len(self._schedule.folds),
            sweep_change=tuple(getattr(self._schedule, "sweep_change", ())),
            coarse_change=tuple(getattr(self._schedule, "coarse_change", ())))

    # -- start-up ----------------------------------------------------------------------------

    def block_shape(self) -> int:
        """T, the padded frames of this solver's blocks (full mode: for `n_frames`)."""
        if self.mode == "full":
            n = self.n_frames or self._store.received or 1
            return time_bucket(n) if n <= self._schedule.block else self._schedule.block
        if self.mode == "per_frame":
            return 1
        n = self.n_frames if self.n_frames else self.lookahead + 1
        return stream_length(self.lookahead, self._schedule.tail, n)

    def precompile(self, example: FrameData | None = None, *, background: bool = True):
        """Compile the solve for the block shape this run will use, ahead of the first frame.

        `example`: a frame like the clip's (its faces and lines set the face slots, the line
        rows and the face window; None: an empty frame). With `background=True` it runs in a
        thread, which it returns (join it to wait); the first solve waits for it. Compiled
        code lands in the persistent compilation cache, so the next run of the same shape
        only loads it.
        """
        if example is None:
            example = frame_data(self.cfg, max(self.cfg.width, self.cfg.height))
        T = self.block_shape()

        def work():
            with self._lock:
                slots = SlotAssigner().assign(example.face_ids.tolist())
                self._driver.warm_up(example, slots, T)

        if not background:
            work()
            return None
        th = threading.Thread(target=work, name="jaxwarp-precompile", daemon=True)
        th.start()
        return th
