"""The block driver: every mode's solves go through `BlockDriver.solve`.

A block is a run of consecutive frames solved jointly (Eq. total_cost_video over those frames).
The driver assigns nothing and remembers little: the caller hands it the frames, their face slots
(`SlotAssigner`), the frames held fixed before and after the block (`Held`) and a warm start. It
buckets the sizes so that compiled code is reused — T (frames per block, padded), F (face slots)
and K (line rows per quad) grow to a few sizes and never shrink — pads the frames into a `Block`
(`stack_block`), solves it (`solve_block`) and reports what the solve did: iterations, the error
estimate, whether it converged and whether it compiled.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import jax
import numpy as np
from jaxtyping import Float

from .._config import Config
from ..energy import FrameData, bucket, stack_block
from ..energy._data import MAX_ROWS_PER_QUAD
from ._core import (block_gradient, compile_count, compile_solve_block, held_after, host_start,
                    solve_block)
from ._normal import face_window

__all__ = ["BlockDriver", "BlockResult", "Held", "SlotAssigner", "time_bucket", "MIN_SLOTS"]

MIN_SLOTS = 2  # face slots of the smallest block
_FORGET = 64  # frames: a track unseen this long past its reservation gives its slot up


def time_bucket(n: int) -> int:
    """Padded block length for n frames: 1, 2, 4, 8, then 2^k times 1, 1.25, 1.5 or 1.75
    (waste < 20 %, and a new compile only every ~1.2x in length)."""
    if n <= 8:
        return bucket(n)
    p = 1 << (n.bit_length() - 1)  # p <= n < 2p
    for step in (p, p * 5 // 4, p * 3 // 2, p * 7 // 4, 2 * p):
        if n <= step:
            return step
    return 2 * p


class SlotAssigner:
    """Online assignment of track ids to face slots, frame by frame in order.

    A track keeps its slot while it is seen; a new track takes the lowest free slot. The same
    track in the same slot in two consecutive frames is what the coherence term links. With
    `reserve` R > 0 a track's slot stays reserved for R frames after it was last seen, so that
    a track back from a gap of up to R frames (or filled into it, `fill_frame`) finds its slot.
    """

    def __init__(self, reserve: int = 0):
        self.reserve = int(reserve)
        self._slot_of: dict[int, int] = {}
        self._seen: dict[int, int] = {}  # track -> the last frame it was seen in
        self._frame = -1

    def slot_of(self, tid: int) -> int | None:
        """The slot of a track seen before (None: never seen)."""
        return self._slot_of.get(tid)

    def assign(self, track_ids) -> dict[int, int]:
        """The slots of the next frame's tracks: a dict track_id -> slot."""
        self._frame += 1
        n = self._frame
        ids = [int(t) for t in track_ids]
        present = set(ids)
        reserved = {s for t, s in self._slot_of.items()
                    if t not in present and n - self._seen.get(t, -10**9) <= self.reserve}
        out: dict[int, int] = {}
        used: set[int] = set(reserved)
        for tid in ids:
            s = self._slot_of.get(tid)
            if s is not None and s not in used:
                out[tid] = s
                used.add(s)
        for tid in ids:
            if tid in out:
                continue
            s = 0
            while s in used:
                s += 1
            out[tid] = s
            used.add(s)
            self._slot_of[tid] = s
        for tid in ids:
            self._seen[tid] = n
        # forget tracks long gone, so that an hours-long stream holds a bounded state
        for tid in [t for t, last in self._seen.items() if n - last > self.reserve + _FORGET]:
            del self._seen[tid], self._slot_of[tid]
        return out


@dataclass(frozen=True)
class Held:
    """A frame held fixed beside a block: its displacement (R, C, 2), its similarities by slot
    (F, 4) and its track -> slot map."""

    x: Float[np.ndarray, "R C 2"]
    theta: Float[np.ndarray, "F 4"]
    slots: dict


@dataclass(frozen=True)
class BlockResult:
    """What one block solve gives back.

    Attributes:
        X: (n, R, C, 2) float64 displacements of the block's n frames.
        theta: (n, F, 4) float64 similarities by slot, about the face centres.
        error_px: the solve's estimated largest vertex error, px.
        iterations: CG steps (all Gauss-Newton steps together).
        converged: whether the solve met its tolerance.
        compiles: the solve variants compiled for it (0: the compiled code was reused).
        shape: (T, F, K) the padded frames, face slots and line rows per quad.
    """

    X: Float[np.ndarray, "n R C 2"]
    theta: Float[np.ndarray, "n F 4"]
    error_px: float
    iterations: int
    converged: bool
    compiles: int
    shape: tuple[int, int, int]


def _theta_rows(theta, F: int) -> np.ndarray:
    out = np.tile([1.0, 0.0, 0.0, 0.0], (F, 1))
    if theta is not None:
        theta = np.asarray(theta, np.float64)
        k = min(F, theta.shape[0])
        out[:k] = theta[:k]
    return out


class BlockDriver:
    """Solves blocks of frames for one configuration: the one place every mode solves through.

    `temporal=False` drops the temporal and coherence terms, `lines=False` the line term
    (per-frame mode: Shih et al. 2019 have neither). The sizes F and the face window only
    grow, per driver, so that a stream compiles a few variants at its start and then none.
    K, the line rows per quad, is always `MAX_ROWS_PER_QUAD` with lines: eight rows hold any
    quad's line energy exactly (`stack_block`), the CG iterations never see K (the stencil
    holds each quad's 8 x 8 Gram matrix), and one K means one variant fewer for every clip whose
    busiest quad has fewer pieces (a variant loaded from the disk cache costs about 1 s).
    """

    def __init__(self, cfg: Config, *, temporal: bool = True, lines: bool = True):
        self.cfg = cfg
        self.temporal, self.lines = bool(temporal), bool(lines)
        self.F = MIN_SLOTS
        self.K = MAX_ROWS_PER_QUAD if self.lines else 1
        self._windows: dict[tuple, tuple[int, int]] = {}  # (T, F, K) -> largest face window
        self.solves = 0
        self.iterations = 0
        self.compiles = 0
        self.max_error_px = 0.0
        self.converged = True

    def sizes(self, frames: Sequence[FrameData], slots: Sequence[dict]) -> tuple[int, int]:
        """(F, K) for these frames: the driver's F grown to fit them, and its one K."""
        need = max([max(s.values(), default=-1) + 1 for s in slots] + [0])
        return max(self.F, bucket(need, MIN_SLOTS)), self.K

    def _stack(self, frames, slots, T, before, after, before2=None, after2=None):
        """The padded `Block` of the frames, its `HeldAfter` (or None) and its (T, F, K);
        `before2` and `after2` are the frames held two before and two after (only the
        second-difference term, `Config.accel`, reads them)."""
        cfg = self.cfg
        n = len(frames)
        if n == 0:
            raise ValueError("a block needs at least one frame")
        T = int(T or time_bucket(n))
        self.F, self.K = F, K = self.sizes(frames, slots)
        kw = {}
        if self.temporal and before is not None:
            kw = dict(prev_x=before.x, prev_theta=_theta_rows(before.theta, F),
                      prev_tracks=before.slots,
                      prev2_x=None if before2 is None else before2.x)
        block = stack_block(cfg, list(frames), list(slots), T, F, K, temporal=self.temporal,
                            lines=self.lines, **kw)
        hold = None
        if self.temporal and after is not None:
            hold = held_after(block, cfg, n, after.x, after.theta, after.slots, slots[n - 1],
                              x2=None if after2 is None else after2.x,
                              before=before is not None)
        return block, hold, (T, F, K)

    def _window(self, block, key) -> tuple[int, int]:
        wr, wc = face_window(block)
        old = self._windows.get(key, (0, 0))
        window = self._windows[key] = (max(wr, old[0]), max(wc, old[1]))
        return window

    def gradient(self, frames: Sequence[FrameData], slots: Sequence[dict], y: Sequence, *,
                 T: int | None = None, before: Held | None = None,
                 after: Held | None = None, before2: Held | None = None,
                 after2: Held | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The energy's gradient at y (per frame (X, theta)) with respect to the frames'
        unknowns, with the neighbours held: ((n, R, C, 2), (n, F, 4)) float64. With both
        neighbours held (two each way with `Config.accel`) it is the whole clip's gradient
        restricted to these frames."""
        n = len(frames)
        block, hold, (T, F, K) = self._stack(frames, slots, T, before, after, before2, after2)
        y0 = tuple(jax.device_put(a) for a in host_start(block, list(y)))
        c0 = compile_count()
        gX, gth = block_gradient(block, y0, self.cfg, after=hold)
        self.compiles += compile_count() - c0
        return np.asarray(gX, np.float64)[:n], np.asarray(gth, np.float64)[:n]

    def solve(self, frames: Sequence[FrameData], slots: Sequence[dict], *, T: int | None = None,
              before: Held | None = None, after: Held | None = None,
              warm: Sequence | None = None, before2: Held | None = None,
              after2: Held | None = None) -> BlockResult:
        """Solve frames (n <= T `FrameData`) as one block.

        Args:
            slots: per frame, track_id -> slot.
            T: the padded length (default `time_bucket(n)`).
            before, after: the frames held fixed just before and just after the block, or None
                (ignored without the temporal terms).
            before2, after2: the frames held two before and two after it, or None: the
                second-difference term (`Config.accel`) reaches them (ignored without it, and
                `before2` without `before`).
            warm: per frame an (X (R, C, 2), theta (F', 4)) to start from, or None (identity).
        """
        n = len(frames)
        block, hold, key = self._stack(frames, slots, T, before, after, before2, after2)
        T, F, K = key
        # made on the host and put on the device as they are: no device op to compile
        y0 = tuple(jax.device_put(a) for a in host_start(block, None if warm is None else list(warm)))
        window = self._window(block, key)
        c0 = compile_count()
        sol = solve_block(block, y0, self.cfg, after=hold, window=window)
        X = np.asarray(sol.X, np.float64)[:n]
        theta = np.asarray(sol.theta, np.float64)[:n]
        res = BlockResult(X=X, theta=theta, error_px=float(sol.error_px),
                          iterations=int(sol.iterations), converged=bool(sol.ok),
                          compiles=compile_count() - c0, shape=key)
        self.solves += 1
        self.iterations += res.iterations
        self.compiles += res.compiles
        self.max_error_px = max(self.max_error_px, res.error_px)
        self.converged &= res.converged
        return res

    def warm_up(self, example: FrameData, slots: dict, T: int) -> int:
        """Compile the solve of a T-frame block of frames like `example` (its faces and lines
        set F, K and the face window, which the driver then keeps); the compiles it took."""
        F, K = self.sizes([example], [slots])
        self.F, self.K = F, K
        block = stack_block(self.cfg, [example], [slots], T, F, K, temporal=self.temporal,
                            lines=self.lines)
        key = (T, F, K)
        wr, wc = face_window(block)
        old = self._windows.get(key, (0, 0))
        window = self._windows[key] = (max(wr, old[0]), max(wc, old[1]))
        c0 = compile_count()
        y0 = tuple(jax.device_put(a) for a in host_start(block))
        compile_solve_block(block, y0, self.cfg, window=window)  # compiled or loaded, not run
        n = compile_count() - c0
        self.compiles += n
        return n

