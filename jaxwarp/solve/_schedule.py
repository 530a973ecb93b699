"""The modes as schedules of blocks over one `BlockDriver`.

- sequential K, stride S (Eq. temporal_term_seq plus K lookahead frames): once frame n + K has
  arrived, frames n .. n + K are one block, frame n - 1 is held at the mesh already emitted for
  it, and frames n .. n + S - 1 are emitted. With the second-difference term (`Config.accel`,
  ours) frame n - 2 is held as emitted too: it ties the velocity across the emitted frame.
- the tail (`Config.tail`, ours; both modes above): a block whose lookahead is full appends
  `tail` frames predicted after frame n + K (`extrapolate`: the faces moved on at constant
  velocity), so that its last frames are not free; the block is K + 1 + tail frames long.
- window P, K: the same block, with the P past frames n - P .. n - 1 held at their emitted
  meshes. Under the paper's first-difference temporal and coherence terms only frame n - 1 of
  them enters the energy, so the solve is sequential K's: a window never moves a frame it has
  emitted, and P cannot add wobble. (A free past, as this mode solved before, re-solved frames
  the viewer had already seen and wobbled every P + 1 frames.) With `Config.accel` frames n - 1
  and n - 2 enter, as in sequential K.
- per_frame (Shih et al. 2019): each frame its own block, without the temporal and line terms.
- full (Eq. total_cost_video over the whole clip): one block for a clip of up to `FULL_BLOCK`
  frames. A longer clip is solved by block Gauss-Seidel in blocks of `FULL_BLOCK` frames (one
  compile): a forward sweep (the frame before each block held, the frame after it free), then
  cycles of a coarse correction in time (`_coarse`: the same energy on every k-th frame, for the
  error that is smooth over hundreds of frames, which sweeps alone remove slowly) and a sweep
  with both neighbours held (two frames each way with `Config.accel`, whose second differences
  reach that far), the block boundaries moved by half a block from one sweep to the
  next, until a cycle changes less than `FULL_TOL` (at most `FULL_CYCLES`). Each block solve is
  exact for its neighbours, so this converges to the joint solve (0.002 px on 1000 frames at
  1080p, bench/full_segments.py). The last sweep emits block by block. A clip longer than
  `FULL_WINDOW` frames is solved in windows of that many frames, each emitting all but its last
  `FULL_OVERLAP` (its lookahead) and holding the frame before it as emitted; a window holds
  only its own meshes (a few tens of MB at 1080p), so memory does not grow with the clip.

Every emitted mesh is checked for folds (`prevent_folds`) and is the mesh held for the next block.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Iterator, NamedTuple

import numpy as np
from jaxtyping import Float

from .._config import Config
from ..energy import bucket
from ._coarse import coarse_correction, coarse_step, nodes
from ._driver import MIN_SLOTS, BlockDriver, BlockResult, Held, time_bucket
from ._fold import prevent_folds
from ._frames import FrameStore
from ._gaps import extrapolate

__all__ = ["Emitted", "paper_similarity", "stream_length", "StreamSchedule", "FullSchedule",
           "FULL_BLOCK", "FULL_CYCLES", "FULL_WINDOW", "FULL_OVERLAP"]

FULL_BLOCK = 128  # full mode: frames per block of a long clip (fits 2 GB at 1080p)
FULL_WINDOW = 2048  # full mode: the frames of one Gauss-Seidel window of a long clip
FULL_OVERLAP = 512  # full mode: a window's frames after those it emits (lookahead)
FULL_CYCLES = 4  # full mode: the most coarse-correction + sweep cycles per window
FULL_TOL = 0.02  # px: a window's cycles stop once a coarse step and a sweep change less
WARN_STRENGTH = 0.9  # a fold prevented with a smaller strength than this warns (`_emit`)


class Emitted(NamedTuple):
    """One frame's solved mesh.

    Attributes:
        index: the frame's index in the stream (0, 1, ...).
        mesh: (R, C, 2) float64 output positions of the grid's vertices.
        similarity: track_id -> (a, b, t_x, t_y) in the paper's convention (Eq. face_affine),
            for the faces in the frame (gap-filled ones included).
        error_px: the estimated largest vertex error of the solve behind it, px (full mode's
            Gauss-Seidel: with the last sweep's change added).
        iterations: the CG steps of the solve behind it.
        converged: whether that solve met its tolerance.
        strength: 1, or below where the correction was changed so that no quad folds
            (`prevent_folds`): 1 - the largest change / the largest displacement, which is t
            for a frame scaled by t.
        slots: track_id -> face slot, for the faces in `similarity`.
        theta: (F, 4) the slots' similarities (a, b, t_x, t_y) about the face centres, as the
            solver holds them (what a block after this frame is tied to).
    """

    index: int
    mesh: Float[np.ndarray, "R C 2"]
    similarity: dict
    error_px: float
    iterations: int
    converged: bool
    strength: float = 1.0
    slots: dict = {}
    theta: np.ndarray | None = None


def paper_similarity(theta_row, centre) -> np.ndarray:
    """(a, b, t) about the face centre -> (a, b, t_paper), t_paper = t + u_bar - S u_bar."""
    a, b, tx, ty = theta_row
    cx, cy = centre
    return np.array([a, b, tx + cx - (a * cx + b * cy), ty + cy - (-b * cx + a * cy)])


@dataclass
class _Base:
    cfg: Config
    grid: np.ndarray
    store: FrameStore
    driver: BlockDriver
    folds: list = field(default_factory=list)  # (index, strength) of the frames changed

    def _emit(self, m: int, X, theta, fd, slots, res: BlockResult, error_px=None):
        X, t, scaled = prevent_folds(self.grid, X)
        if t < 1.0:  # smoothed where it folded (a head at the border), or scaled
            self.folds.append((m, t))
        if scaled or t < WARN_STRENGTH:  # more than a local touch: tell the user
            warnings.warn(
                "jaxwarp: the correction would fold the mesh (is the focal length right? the "
                "field of view is very wide): such frames are smoothed where they fold or "
                "scaled toward the grid, so that every quad keeps a positive area "
                "(Emitted.strength, SolverStats.folds)",
                RuntimeWarning, stacklevel=4)
        given = set(self.store.ids[m])  # the input's faces (not the gap-filled ones)
        sim = {tid: paper_similarity(theta[slots[tid]], fd.face_centre[k])
               for k, tid in enumerate(fd.face_ids.tolist()) if tid in given}
        err = res.error_px if error_px is None else error_px
        e = Emitted(m, self.grid + X, sim, float(err), res.iterations, res.converged, float(t),
                    {tid: slots[tid] for tid in sim}, np.array(theta, np.float64))
        return e, X


def stream_length(lookahead: int, tail: int, received: int) -> int:
    """T, the padded frames of a streaming block once `received` frames have arrived: K + 1
    plus the tail's frames (`Config.tail`) from the first full window on, the stream itself
    (bucketed) while it is shorter than K + 1."""
    if received > lookahead:
        return lookahead + 1 + tail
    return min(lookahead + 1, time_bucket(max(received, 1)))


class StreamSchedule(_Base):
    """Sequential, window and per-frame modes: one block per emitted run of `stride` frames."""

    def __init__(self, cfg, grid, store, driver, *, past: int, lookahead: int, stride: int):
        super().__init__(cfg, grid, store, driver)
        self.past, self.lookahead, self.stride = past, lookahead, stride
        # only what has arrived decides the tail (not a clip length given ahead), so a stream
        # pushed frame by frame gives the meshes of `solve_meshes` on the same frames
        self.tail = cfg.tail if driver.temporal and lookahead else 0
        self.next = 0
        self._held: Held | None = None  # frame next - 1 as emitted
        self._held2: Held | None = None  # frame next - 2 (the second-difference term reads it)
        self._warm: dict[int, tuple] = {}  # frame -> (X, theta) of the latest block holding it

    def has_ready(self) -> bool:
        """Whether `ready()` has a block to solve (cheap; takes no lock)."""
        return self.next + self.lookahead < self.store.received

    def ready(self) -> list[Emitted]:
        out = []
        while self.next + self.lookahead < self.store.received:
            out.extend(self._block())
        return out

    def rest(self) -> Iterator[Emitted]:
        while self.next < self.store.received:
            yield from self._block()

    def _block(self) -> list[Emitted]:
        n, received = self.next, self.store.received
        count = min(self.stride, received - n)
        hi = min(received - 1, n + self.lookahead)
        idx = list(range(n, hi + 1))
        got = [self.store.frame(i) for i in idx]
        frames, slots = [g[0] for g in got], [g[1] for g in got]
        # one padded length for the whole stream: K + 1 (and the tail), or the stream itself
        # while shorter
        T = stream_length(self.lookahead, self.tail, received)
        solved = list(idx)
        if self.tail and hi == n + self.lookahead:  # frames after hi not seen yet: predicted
            step = min(2, len(frames) - 1)
            frames += extrapolate(self.cfg, frames[-1 - step], frames[-1], step, self.tail)
            slots += [slots[-1]] * self.tail
            solved += list(range(hi + 1, hi + 1 + self.tail))
        # warm start: each frame as the last block solved it (a frame that was that block's
        # predicted tail starts from its prediction), past its end the last frame it solved
        last = self._warm.get(max(self._warm)) if self._warm else None
        warm = [self._warm.get(i, last) for i in solved]
        res = self.driver.solve(frames, slots, T=T, before=self._held, warm=warm,
                                before2=self._held2)
        self._warm = {i: (res.X[j], res.theta[j]) for j, i in enumerate(solved)}
        out = []
        for m in range(n, n + count):
            j = m - n
            e, X = self._emit(m, res.X[j], res.theta[j], frames[j], slots[j], res)
            self._held2 = self._held
            self._held = Held(X, res.theta[j].copy(), dict(slots[j]))
            self._warm[m] = (X, res.theta[j])
            out.append(e)
        self.next = n + count
        for i in [i for i in self._warm if i < self.next]:
            del self._warm[i]
        self.store.drop(self.next)
        return out


class FullSchedule(_Base):
    """Full mode: nothing is solved before `rest()`, which yields the frames block by block."""

    def __init__(self, cfg, grid, store, driver, *, block: int = FULL_BLOCK,
                 cycles: int = FULL_CYCLES, window: int = FULL_WINDOW,
                 overlap: int = FULL_OVERLAP):
        super().__init__(cfg, grid, store, driver)
        self._held: Held | None = None  # the last frame emitted
        self._held2: Held | None = None  # the one before it (for the second-difference term)
        self.block, self.cycles = int(block), int(cycles)
        self.window, self.overlap = max(int(window), 2 * int(block)), int(overlap)
        self.sweep_change: list[float] = []  # per sweep, the largest vertex change it made
        self.coarse_change: list[float] = []  # per coarse step, its largest correction

    def has_ready(self) -> bool:
        return False

    def ready(self) -> list[Emitted]:
        return []

    def rest(self) -> Iterator[Emitted]:
        n = self.store.received
        if n == 0:
            return
        if n <= self.block:
            got = [self.store.frame(i) for i in range(n)]
            frames, slots = [g[0] for g in got], [g[1] for g in got]
            res = self.driver.solve(frames, slots, T=time_bucket(n))
            for m in range(n):
                yield self._emit(m, res.X[m], res.theta[m], frames[m], slots[m], res)[0]
            return
        need = max(max(sl.values(), default=-1) + 1 for sl in self.store.slots.values())
        self.driver.F = max(self.driver.F, bucket(need, MIN_SLOTS))
        W, E = self.window, self.window - self.overlap
        k = coarse_step(min(n, W))
        a, warm = 0, None
        while a < n:
            b = n if n - a <= W else a + W
            end = b if b == n else a + E
            warm = yield from self._window(a, b, end, k, warm)
            a = end

    def _window(self, a: int, b: int, end: int, k: int, warm):
        """Solve frames a .. b - 1 (frame a - 1 held as emitted, frame b free) and emit a ..
        end - 1; returns the window's meshes from `end` on, the next window's warm start."""
        B, F, cfg = self.block, self.driver.F, self.cfg
        n = b - a
        slots: list = [None] * n

        def fetch(lo, hi):  # frames a + lo .. a + hi - 1, expanded only while their block runs
            got = [self.store.frame(a + j) for j in range(lo, hi)]
            for j, g in zip(range(lo, hi), got):
                slots[j] = g[1]
            return [g[0] for g in got], [g[1] for g in got]

        X = np.zeros((n, cfg.rows, cfg.cols, 2), np.float32)
        TH = np.tile(np.array([1.0, 0.0, 0.0, 0.0], np.float32), (n, F, 1))
        known = 0  # frames a .. a + known - 1 start from the last window's meshes
        if warm is not None:
            wX, wT = warm
            known = min(n, len(wX))
            X[:known], TH[:known, :wT.shape[1]] = wX[:known], wT[:known, :F]
        first, first2 = self._held, self._held2

        def held(j, upto=n):  # frame a + j as held: an emitted frame before the window, the
            # state, or None (none there, or at or after `upto`)
            if j < -2 or j >= upto:
                return None
            if j < 0:
                return first if j == -1 else first2
            return Held(X[j].astype(np.float64), TH[j].astype(np.float64), slots[j])

        def solve(lo, hi, upto: int):  # the frames after the block held up to frame upto
            frames, sl = fetch(lo, hi)
            res = self.driver.solve(frames, sl, T=B, before=held(lo - 1), after=held(hi, upto),
                                    before2=held(lo - 2), after2=held(hi + 1, upto),
                                    warm=[(X[j], TH[j]) for j in range(lo, hi)])
            change = float(np.abs(res.X - X[lo:hi]).max())
            X[lo:hi], TH[lo:hi] = res.X, res.theta
            return res, change, frames

        # a forward sweep: the frame after a block free unless it has a mesh already
        for lo in range(0, n, B):
            solve(lo, min(n, lo + B), upto=known)
        for c in range(self.cycles):
            gX = np.zeros(X.shape, np.float32)
            gT = np.zeros(TH.shape, np.float32)
            for lo in range(0, n, B):
                hi = min(n, lo + B)
                frames, sl = fetch(lo, hi)
                gX[lo:hi], gT[lo:hi] = self.driver.gradient(
                    frames, sl, [(X[j], TH[j]) for j in range(lo, hi)], T=B,
                    before=held(lo - 1), after=held(hi), before2=held(lo - 2),
                    after2=held(hi + 1))
            nd = nodes(n, k)
            dX, dT, _, _ = coarse_correction(cfg, [self.store.frame(a + j)[0] for j in nd],
                                             slots, gX, gT, k, held_before=first is not None,
                                             F=F, held_before2=first2 is not None)
            X += dX
            TH += dT
            step = float(np.abs(dX).max())
            self.coarse_change.append(step)
            last = (c == self.cycles - 1 or (step < FULL_TOL and self.sweep_change
                                            and self.sweep_change[-1] < FULL_TOL))
            off = B // 2 if c % 2 == 0 else B
            cuts = [0] + list(range(off, n, B)) + [n]
            swept = 0.0
            for lo, hi in zip(cuts[:-1], cuts[1:]):
                res, change, frames = solve(lo, hi, upto=n)
                swept = max(swept, change)
                if last:
                    for j in range(lo, min(hi, end - a)):
                        e, Xj = self._emit(a + j, X[j].astype(np.float64),
                                           TH[j].astype(np.float64), frames[j - lo], slots[j],
                                           res, error_px=res.error_px + change)
                        X[j] = Xj
                        self._held2 = self._held
                        self._held = Held(Xj, TH[j].astype(np.float64), dict(slots[j]))
                        yield e
            self.sweep_change.append(swept)
            if last:
                break
        return X[end - a:].copy(), TH[end - a:].copy()
