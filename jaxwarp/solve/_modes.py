"""The four modes, all built on `solve_block`.

- full: the whole video jointly (Eq. total_cost_video): one block up to `FULL_SEGMENT` +
  `FULL_MARGIN` frames; a longer video is solved in segments of `FULL_SEGMENT` emitted frames, each
  with `FULL_MARGIN` frames of lookahead after it and the frame before it held at the mesh already
  emitted for it (`full_segments`). The energy only links neighbouring frames, so holding the
  frame before a segment at its joint optimum leaves the segment's optimum unchanged; the
  lookahead stands for the rest of the video, which is exact only as far as the margin reaches
  (see `full_segments`), while a block's memory stays bounded.
- window: frame n is solved in frames [n - P, n + K]; those are free, frame n - P - 1 is held at
  the mesh already emitted for it, and only frame n's mesh is emitted.
- sequential: Eq. temporal_term_seq, the previous mesh held fixed, plus K lookahead frames
  (a window with P = 0).
- per_frame: Shih et al. 2019: the spatial terms alone, each frame on its own.

Shapes are bucketed so that compiled code is reused: T (frames per block), F (face slots) and K
(line rows per quad) are padded to a few sizes and grow only when a video needs more.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Iterator, Sequence

import jax
import numpy as np

from .._config import Config
from ..energy import FrameData, as_frame_data, bucket, rows_bucket, stack_block
from ..projection import uniform_grid
from ._core import identity_start, solve_block

__all__ = ["SolveResult", "SlotAssigner", "StreamingSolver", "solve_meshes", "MODES",
           "time_bucket", "Segment", "full_segments", "FULL_SEGMENT", "FULL_MARGIN",
           "check_stride"]

MODES = ("full", "window", "sequential", "per_frame")
_MIN_F = 2
_PER_FRAME_CHUNK = 32
FULL_SEGMENT = 64  # full mode: frames emitted per block of a long video (see full_segments)
FULL_MARGIN = 64  # full mode: lookahead frames solved after each segment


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
    """Online assignment of track ids to face slots.

    A track keeps its slot while it is seen; a new track takes the lowest free slot. The same
    track in the same slot in two consecutive frames is what the coherence term links.
    """

    def __init__(self):
        self._slot_of: dict[int, int] = {}

    def assign(self, track_ids) -> dict[int, int]:
        out: dict[int, int] = {}
        used: set[int] = set()
        for tid in track_ids:
            s = self._slot_of.get(tid)
            if s is not None and s not in used:
                out[tid] = s
                used.add(s)
        for tid in track_ids:
            if tid in out:
                continue
            s = 0
            while s in used:
                s += 1
            out[tid] = s
            used.add(s)
            self._slot_of[tid] = s
        return out


@dataclass
class SolveResult:
    """Meshes (N, R, C, 2) (output positions of the grid's vertices), similarities per track in
    the paper's convention (a, b, t_x, t_y) of Eq. face_affine, NaN where the face is absent, the
    estimated vertex error in px per frame and whether every solve met its tolerance."""

    meshes: np.ndarray
    grid: np.ndarray
    similarity: dict
    error_px: np.ndarray
    converged: bool
    slots: list = field(default_factory=list)


def _paper_similarity(theta_row, centre):
    """(a, b, t) about the centre -> (a, b, t_paper) with t_paper = t + u_bar - S u_bar."""
    a, b, tx, ty = theta_row
    cx, cy = centre
    return np.array([a, b, tx + cx - (a * cx + b * cy), ty + cy - (-b * cx + a * cy)])


def _collect(frames, slots, thetas, n_frames):
    sim: dict[int, np.ndarray] = {}
    for n, (fd, sl, th) in enumerate(zip(frames, slots, thetas)):
        for k, tid in enumerate(fd.face_ids.tolist()):
            if tid not in sim:
                sim[tid] = np.full((n_frames, 4), np.nan)
            sim[tid][n] = _paper_similarity(th[sl[tid]], fd.face_centre[k])
    return sim


def _report(ok: bool, err: float):
    if not ok:
        warnings.warn(
            f"jaxwarp: the mesh solve did not reach its tolerance (estimated vertex error "
            f"{err:.3g} px); raise max_iters or check the input", RuntimeWarning, stacklevel=3)


def _solve_chunk(cfg, frames, slots, *, temporal, lines, T=None):
    n = len(frames)
    T = T or time_bucket(n)
    F = bucket(max([max(s.values(), default=-1) + 1 for s in slots] + [0]), _MIN_F)
    K = rows_bucket(frames) if lines else 1
    block = stack_block(cfg, frames, slots, T, F, K, temporal=temporal, lines=lines)
    sol = solve_block(block, identity_start(block), cfg)
    return (np.asarray(sol.X, np.float64)[:n], np.asarray(sol.theta, np.float64)[:n],
            float(sol.error_px), bool(sol.ok))


@dataclass
class Segment:
    """Frames start .. start + n - 1 of a full-mode solve (`full_segments`).

    Attributes:
        meshes: (n, R, C, 2) output positions of the grid's vertices.
        theta: (n, F, 4) the similarities of the face slots, about the face centres.
        slots: n dicts track_id -> slot.
        similarity: track_id -> (n, 4) in the paper's convention, NaN where the face is absent.
        error_px: (n,) the estimated vertex error of the solve behind each frame.
        converged: whether that solve met its tolerance.
    """

    start: int
    meshes: np.ndarray
    theta: np.ndarray
    slots: list
    similarity: dict
    error_px: np.ndarray
    converged: bool


def _warm_start(y0, warm, lo: int, F: int):
    """y0 with the frames the previous block solved (and the rest at its last frame)."""
    if warm is None:
        return y0
    wlo, wX, wth = warm
    X0, th0 = np.array(y0[0]), np.array(y0[1])
    n = X0.shape[0]
    src = np.clip(np.arange(lo, lo + n) - wlo, 0, wX.shape[0] - 1)
    k = min(F, wth.shape[1])
    X0[:] = wX[src]
    th0[:, :k] = wth[src, :k]
    return jax.numpy.asarray(X0, X0.dtype), jax.numpy.asarray(th0, th0.dtype)


def full_segments(cfg: Config, frames: Sequence, segment: int | None = None,
                  margin: int | None = None) -> Iterator[Segment]:
    """Full mode (Eq. total_cost_video over the whole video), one `Segment` at a time, in order.

    `frames` is a sequence of `FrameData` or `CompactFrame` (expanded only while its segment is
    solved). `segment` and `margin` default to `FULL_SEGMENT` and `FULL_MARGIN`. Up to
    segment + margin frames are one block, as they always were. A longer video is
    solved in blocks of frames [s, s + segment + margin): frame s - 1 is held at the mesh and
    similarities already emitted for it (the link `StreamingSolver` uses), frames s .. s +
    segment - 1 are emitted and the margin is lookahead; the last block emits all it holds. Every
    block has the same padded length, so one compile serves all of them.

    The defaults bound the memory: a 128-frame block at 1080p with K = 8 line rows a quad takes
    about 0.3 GB of solver buffers (1 GB of peak RSS with the compile), so that full mode fits in
    2 GB with perception and the codecs. The price is accuracy: the energy couples frames over a
    long range (lambda_t = 128 on the default mesh: what a frame changes decays by about e every
    50 frames), so with 64 frames of margin the meshes differ from one joint block over the whole
    video by up to several px (8 px on `bench/_problems.py`'s 1080p problem); 0.01 px needs about
    512 frames of margin. On coarser meshes and weaker temporal weights it decays much faster.
    """
    segment = int(FULL_SEGMENT if segment is None else segment)
    margin = int(FULL_MARGIN if margin is None else margin)
    if segment < 1 or margin < 0:
        raise ValueError(f"segment must be >= 1 and margin >= 0, got {segment}, {margin}")
    n = len(frames)
    if n == 0:
        raise ValueError("no frames to solve")
    grid = uniform_grid(cfg.height, cfg.width, cfg.rows, cfg.cols)
    assigner = SlotAssigner()
    if n <= segment + margin:
        fds = [as_frame_data(cfg, frames[i]) for i in range(n)]
        slots = [assigner.assign(fd.face_ids.tolist()) for fd in fds]
        X, theta, err, ok = _solve_chunk(cfg, fds, slots, temporal=True, lines=True)
        yield Segment(0, grid + X, theta, slots, _collect(fds, slots, theta, n),
                      np.full(n, err), ok)
        return
    T = time_bucket(segment + margin)
    slot_of: dict[int, dict] = {}  # the frames of the current block and the margin
    assigned = 0
    F, K = _MIN_F, 1
    held = warm = None  # (X, theta, slots) of frame s - 1; (lo, X, theta) of the last block
    s = 0
    while s < n:
        hi = min(n, s + segment + margin)
        end = n if hi == n else s + segment
        fds = [as_frame_data(cfg, frames[i]) for i in range(s, hi)]
        for i in range(assigned, hi):  # the assigner runs once over the frames, in order
            slot_of[i] = assigner.assign(fds[i - s].face_ids.tolist())
        assigned = hi
        slots = [slot_of[i] for i in range(s, hi)]
        F = max(F, bucket(max([max(sl.values(), default=-1) + 1 for sl in slots] + [0]), _MIN_F))
        K = max(K, rows_bucket(fds))
        prev_x = prev_theta = prev_tracks = None
        if held is not None:
            prev_x, th, prev_tracks = held
            prev_theta = np.tile([1.0, 0.0, 0.0, 0.0], (F, 1))
            prev_theta[: th.shape[0]] = th[:F]
        block = stack_block(cfg, fds, slots, T, F, K, prev_x=prev_x, prev_theta=prev_theta,
                            prev_tracks=prev_tracks)
        sol = solve_block(block, _warm_start(identity_start(block), warm, s, F), cfg)
        X = np.asarray(sol.X, np.float64)[: hi - s]
        theta = np.asarray(sol.theta, np.float64)[: hi - s]
        m = end - s
        held = (X[m - 1], theta[m - 1], slot_of[end - 1])
        warm = (s, X, theta)
        err, ok = float(sol.error_px), bool(sol.ok)
        yield Segment(s, grid + X[:m], theta[:m], slots[:m],
                      _collect(fds[:m], slots[:m], theta[:m], m), np.full(m, err), ok)
        for i in [i for i in slot_of if i < end]:
            del slot_of[i]
        s = end


def check_stride(stride, mode: str, lookahead: int) -> int:
    """The frames one streaming solve emits: 1 to lookahead + 1 in window and sequential modes,
    1 in the others (they emit as they solve). Raises ValueError otherwise."""
    hi = int(lookahead) + 1 if mode in ("window", "sequential") else 1
    if int(stride) != stride or not 1 <= stride <= hi:
        raise ValueError(f"stride must be an integer from 1 to {hi} (lookahead + 1 in window and "
                         f"sequential modes, 1 otherwise), got {stride!r} in mode {mode}")
    return int(stride)


def solve_meshes(cfg: Config, frames: list[FrameData], mode: str = "full", past: int = 8,
                 lookahead: int = 8, *, stride: int = 1) -> SolveResult:
    """Solve the meshes of a video given its per-frame data, in one of `MODES`.

    `stride` is the window and sequential modes' frames emitted per solve (`StreamingSolver`).
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    stride = check_stride(stride, mode, lookahead)
    n = len(frames)
    if n == 0:
        raise ValueError("no frames to solve")
    grid = uniform_grid(cfg.height, cfg.width, cfg.rows, cfg.cols)
    if mode in ("window", "sequential"):
        st = StreamingSolver(cfg, mode=mode, past=past, lookahead=lookahead, keep_meshes=True,
                             stride=stride)
        for fd in frames:
            st.push(fd)
        st.finish()
        return st.result(frames)
    if mode == "full":
        return _join(list(full_segments(cfg, frames)), grid, n)
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in frames]
    if mode == "per_frame":  # decoupled frames, solved in chunks of one compiled size
        Xs, ths, errs, ok = [], [], [], True
        for i in range(0, n, _PER_FRAME_CHUNK):
            ch = slice(i, i + _PER_FRAME_CHUNK)
            T = min(_PER_FRAME_CHUNK, time_bucket(n))
            X, th, err, ok_c = _solve_chunk(cfg, frames[ch], slots[ch], temporal=False,
                                           lines=False, T=T)
            Xs.append(X)
            ths.append(th)
            errs.extend([err] * len(frames[ch]))
            ok &= ok_c
        F = max(t.shape[1] for t in ths)
        pad = lambda t: np.concatenate(  # noqa: E731
            [t, np.tile([1.0, 0, 0, 0], (t.shape[0], F - t.shape[1], 1))], axis=1)
        X, theta, errs = np.concatenate(Xs), np.concatenate([pad(t) for t in ths]), np.array(errs)
    _report(ok, float(np.max(errs)))
    return SolveResult(meshes=grid + X, grid=grid, similarity=_collect(frames, slots, theta, n),
                       error_px=errs, converged=ok, slots=slots)


def _join(segments: list[Segment], grid: np.ndarray, n: int) -> SolveResult:
    """One `SolveResult` from the segments of a full-mode solve."""
    sim: dict[int, np.ndarray] = {}
    for seg in segments:
        for tid, rows in seg.similarity.items():
            if tid not in sim:
                sim[tid] = np.full((n, 4), np.nan)
            sim[tid][seg.start:seg.start + len(rows)] = rows
    errs = np.concatenate([seg.error_px for seg in segments])
    ok = all(seg.converged for seg in segments)
    _report(ok, float(np.max(errs)))
    return SolveResult(meshes=np.concatenate([seg.meshes for seg in segments]), grid=grid,
                       similarity=sim, error_px=errs, converged=ok,
                       slots=[sl for seg in segments for sl in seg.slots])


class StreamingSolver:
    """Window, sequential and per-frame modes, one frame in at a time.

    `push(fd)` returns the (index, mesh) pairs that can be emitted: frame n comes out once frame
    n + lookahead has arrived. `finish()` emits the rest with the lookahead cut at the end. It
    holds only the last past + lookahead + 1 frames' data.

    `stride` S > 1 trades lookahead for speed: one solve emits S frames, n ... n + S - 1, as soon
    as frame n + lookahead has arrived. No frame waits longer than with S = 1; frame n + j sees
    lookahead - j frames ahead instead of lookahead; and there is one solve per S frames. S = 1
    (the default) is the paper's one emitted frame per solve.

    `keep_meshes=True` keeps every frame's mesh, similarity and error (the meshes, `thetas`,
    `all_slots`, `errors`) for `result()`. Without it nothing grows with the stream's length, so
    a camera pipeline can run it for hours; `converged` and `max_error_px` sum up the frames so far.
    """

    def __init__(self, cfg: Config, mode: str = "window", past: int = 8, lookahead: int = 8,
                 *, keep_meshes: bool = False, stride: int = 1):
        if mode not in ("window", "sequential", "per_frame"):
            raise ValueError(f"streaming mode must be window, sequential or per_frame, got {mode!r}")
        past, lookahead = int(past), int(lookahead)
        if past < 0 or lookahead < 0:
            raise ValueError(f"past and lookahead must be >= 0, got {past}, {lookahead}")
        if mode == "sequential":
            past = 0
        if mode == "per_frame":
            past = lookahead = 0
        self.stride = check_stride(stride, mode, lookahead)
        self.cfg, self.mode, self.past, self.lookahead = cfg, mode, past, lookahead
        self.T = past + lookahead + 1
        self._temporal = mode != "per_frame"
        self._grid = uniform_grid(cfg.height, cfg.width, cfg.rows, cfg.cols)
        self._assigner = SlotAssigner()
        self._frames: dict[int, FrameData] = {}
        self._slots: dict[int, dict] = {}
        self._out: dict[int, tuple] = {}  # index -> (X, theta)
        self._warm = None  # (lo, X, theta) of the last window
        self._received = 0
        self._next = 0
        self._F = _MIN_F
        self._K = 1
        self.max_error_px = 0.0
        self.converged = True
        self._keep = keep_meshes  # then every frame's mesh, similarity, slots and error
        self._meshes: dict[int, np.ndarray] = {}
        self.thetas: list[np.ndarray] = []
        self.all_slots: list[dict] = []
        self.errors: list[float] = []

    def push(self, fd: FrameData) -> list[tuple[int, np.ndarray]]:
        i = self._received
        self._frames[i] = fd
        self._slots[i] = self._assigner.assign(fd.face_ids.tolist())
        if self._keep:
            self.all_slots.append(self._slots[i])
        self._received += 1
        out = []
        while self._next + self.lookahead < self._received:
            out.extend(self._emit(self._next, min(self.stride, self._received - self._next)))
        return out

    def finish(self) -> list[tuple[int, np.ndarray]]:
        out = []
        while self._next < self._received:
            out.extend(self._emit(self._next, min(self.stride, self._received - self._next)))
        return out

    def result(self, frames: list[FrameData]) -> SolveResult:
        """The whole result, after `finish()`; needs `keep_meshes=True`."""
        if not self._keep:
            raise RuntimeError("StreamingSolver(keep_meshes=False) does not keep the meshes")
        n = self._received
        meshes = np.stack([self._meshes[i] for i in range(n)])
        F = max(t.shape[0] for t in self.thetas)
        th = [np.concatenate([t, np.tile([1.0, 0, 0, 0], (F - t.shape[0], 1))]) for t in self.thetas]
        _report(self.converged, self.max_error_px)
        return SolveResult(meshes=meshes, grid=self._grid,
                           similarity=_collect(frames, self.all_slots, th, n),
                           error_px=np.array(self.errors), converged=self.converged,
                           slots=self.all_slots)

    def _emit(self, n: int, count: int = 1) -> list[tuple[int, np.ndarray]]:
        """Solve the window of frame n and emit frames n ... n + count - 1 from it."""
        cfg = self.cfg
        lo = max(0, n - self.past)
        hi = min(self._received - 1, n + self.lookahead)
        idx = list(range(lo, hi + 1))
        frames = [self._frames[i] for i in idx]
        slots = [self._slots[i] for i in idx]
        need_F = max([max(s.values(), default=-1) + 1 for s in slots] + [0])
        self._F = max(self._F, bucket(need_F, _MIN_F))
        if self._temporal:
            self._K = max(self._K, rows_bucket(frames))
        F = self._F
        prev_x = prev_theta = prev_tracks = None
        if self._temporal and lo - 1 in self._out:
            prev_x, th = self._out[lo - 1]
            prev_theta = np.tile([1.0, 0, 0, 0], (F, 1))
            prev_theta[: th.shape[0]] = th[:F]
            prev_tracks = self._slots[lo - 1]
        block = stack_block(cfg, frames, slots, self.T, F, self._K, prev_x=prev_x,
                            prev_theta=prev_theta, prev_tracks=prev_tracks,
                            temporal=self._temporal, lines=self._temporal)
        y0 = identity_start(block)
        if self._warm is not None:  # warm start from the neighbouring window, shifted
            wlo, wX, wth = self._warm
            X0, th0 = np.array(y0[0]), np.array(y0[1])
            for j, i in enumerate(idx):
                src = min(i - wlo, wX.shape[0] - 1)
                if 0 <= src:
                    X0[j] = wX[src]
                    k = min(F, wth.shape[1])
                    th0[j, :k] = wth[src, :k]
            y0 = (jax.numpy.asarray(X0), jax.numpy.asarray(th0))
        sol = solve_block(block, y0, cfg)
        X = np.asarray(sol.X, np.float64)
        theta = np.asarray(sol.theta, np.float64)
        self._warm = (lo, X[: len(idx)], theta[: len(idx)])
        self.converged &= bool(sol.ok)
        emitted = []
        for m in range(n, n + count):
            j = m - lo
            self._out[m] = (X[j], theta[j])
            if self._keep:
                self._meshes[m] = self._grid + X[j]
                self.thetas.append(theta[j].copy())  # not a view that keeps the window
                self.errors.append(float(sol.error_px))
            self.max_error_px = max(self.max_error_px, float(sol.error_px))
            emitted.append((m, self._grid + X[j]))
        last = n + count - 1
        # forget what no later window needs
        for i in [i for i in self._frames if i < last + 1 - self.past]:
            del self._frames[i]
        for held in (self._out, self._slots):  # frame last - past is the next window's held one
            for i in [i for i in held if i < last - self.past]:
                del held[i]
        self._next = last + 1
        return emitted
