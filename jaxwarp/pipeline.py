"""`Corrector`: the one pipeline from frames to corrected frames.

    frame -> perception (what the caller did not give) -> per-frame energy data -> mesh solve
          -> strength blend -> render -> (index, frame, mesh, info)

This is the only place where perception, the frame data, the solve and rendering meet:
`correct_video`, `correct_image`, the command line, `examples/stream.py` and the benchmarks are
loops over it. `push(frame, focal)` takes the next frame and returns the frames whose meshes are
out (frame n leaves once frame n + lookahead has arrived in the streaming modes; in `full` mode
nothing leaves before `finish()`); `finish()` yields the rest, in order.

Full mode keeps a compact record per frame (`compact_frame`, a few kB) and the frames themselves
only with `keep_frames=True`. A caller that streams a long video gives the frames again to
`finish(frames_again=...)` and gets them rendered block by block, so memory stays flat in the
video's length (the command line's two passes).

Observers (`Observer`: the `--debug` writer `jaxwarp.debug.DebugWriter`, the progress bar
`Progress`) see every frame pushed and emitted, with the solver's own similarities. `reset()`
starts a new video and keeps the models loaded and the compiled solves warm, for a worker that
corrects many videos.
"""

from __future__ import annotations

import time
import warnings
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
from jaxtyping import Float, UInt8

from . import baselines as B
from ._checks import (check_focal, check_frame, check_lines, check_mask, check_overrides,
                      check_strength, check_window)
from ._config import Config, make_config
from ._records import (Corrected, CorrectorStats, FrameInfo, FrameInput, Observer, Progress,
                       _Prepared)
from ._stages import StageClock, ahead, limit_threads
from .energy import compact_frame, frame_data, validate_boxes
from .projection import uniform_grid
from .solve import MODES, MeshSolver, check_stride

__all__ = ["Corrector", "Corrected", "FrameInput", "FrameInfo", "CorrectorStats", "Observer",
           "Progress", "METHODS", "similarity_arrays"]

METHODS = B.METHODS  # "ours", the global projections, "shih" and "shih-fir"


# --------------------------------------------------------------------------------------------
# The pipeline
# --------------------------------------------------------------------------------------------


BACKFILL = 24  # full mode's default back-fill, in frames
BACKFILL_BYTES = 256 * 2**20  # ... and the most frame data it holds


def _debug_mesh_size(height: int, width: int) -> tuple[int, int]:
    """The mesh a global projection reports its warp on: 32 cells across the long side."""
    h = max(height, width) / 32
    return max(2, int(round(height / h)) + 1), max(2, int(round(width / h)) + 1)


class Corrector:
    """Correct a video frame by frame: `push(frame, focal)` and, at the end, `finish()`.

    >>> c = Corrector(mode="sequential", lookahead=8)
    >>> for frame in frames:
    ...     for index, out, mesh, info in c.push(frame, focal):
    ...         show(out)
    >>> for index, out, mesh, info in c.finish():
    ...     show(out)

    Args:
        preset: "default" or "paper" (`jaxwarp.PRESETS`), or `config`: a resolved `Config` (its
            height and width must be the frames').
        mode: "full" (the whole video jointly), "window", "sequential" or "per_frame" (see
            `jaxwarp.solve`).
        past, lookahead, stride: the window's P and K (sequential uses K only) and the frames one
            streaming solve emits.
        method: "ours" (default), a global projection ("perspective", "stereographic",
            "pannini", "mercator", "zorin-barr"), "shih" (Shih et al. 2019, per frame) or
            "shih-fir" (with the temporal FIR filter `fir_taps` on its meshes).
        strength: 0 (no correction) to 1 (full): the mesh is blended toward the identity.
        fit, pannini_d, zorin_barr_lambda: the global projections' settings
            (`jaxwarp.baselines`).
        keep_frames: full mode: keep the pushed frames to render them in `finish()` (default).
            With False, give them again to `finish(frames_again=...)`, or get meshes only.
        observers: `Observer`s (the debug writer, a progress bar).
        perception: a `jaxwarp.perception.Perception` to use (default: built on first need with
            `box_scale=face_expand`, so the face regions that lines keep out of follow the config).
        n_frames: the video's length when known: past and lookahead beyond it are clamped (with
            a warning), and full mode compiles its block shape while the frames are perceived.
        backfill: the frames a new face track is followed back by optical flow, so that a head
            that enters, or that the detector finds late, is corrected from its first frame
            (`jaxwarp.perception.FaceBackfill`; frames whose faces are perceived). Perception
            then runs that many frames ahead of the solve. None (default): 24 in full mode, at
            most as many frames as fit in 256 MB, and 0 in the streaming modes, where it would
            add to the latency.
        precompile: compile the solve for the first frame's shapes in the background while the
            next frames are perceived (`MeshSolver.precompile`).
        overrides: single `Config` fields (weights, rows, cols, ...).
    """

    def __init__(self, preset: str = "default", *, config: Config | None = None,
                 mode: str = "full", past: int = 8, lookahead: int = 8, stride: int = 1,
                 method: str = "ours", strength: float = 1.0,
                 fir_taps: int | Sequence[float] | None = None, fit: str = "crop",
                 pannini_d: float = 1.0, zorin_barr_lambda: float = 0.5,
                 keep_frames: bool = True, observers: Iterable[Observer] = (),
                 perception=None, n_frames: int | None = None, precompile: bool = True,
                 backfill: int | None = None, **overrides):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if fit not in B.FITS:
            raise ValueError(f"fit must be one of {B.FITS}, got {fit!r}")
        self.past, self.lookahead, stride = check_window(past, lookahead, stride)
        self.stride = check_stride(stride, mode, lookahead)
        self.strength = check_strength(strength)
        self.method = method
        self.mode = "per_frame" if method in ("shih", "shih-fir") else mode
        self.fir_taps = None
        if method == "shih-fir":
            self.fir_taps = B.fir_taps(B.DEFAULT_FIR_TAPS if fir_taps is None else fir_taps)
        self._global_kw = dict(fit=fit, strength=self.strength, pannini_d=pannini_d,
                               zorin_barr_lambda=zorin_barr_lambda)
        self.preset, self._config = preset, config
        self.overrides = check_overrides(overrides)
        if config is None:  # preset and overrides are checked now, on a stand-in frame size
            make_config(preset, height=480, width=640, **self.overrides)
        elif overrides:
            raise ValueError("give a config or overrides, not both (config.replace(...) "
                             "changes a config)")
        self.keep_frames = bool(keep_frames)
        self.n_frames = None if n_frames is None else int(n_frames)
        self.precompile = bool(precompile)
        if backfill is not None and not (isinstance(backfill, (int, np.integer))
                                         and not isinstance(backfill, bool) and backfill >= 0):
            raise ValueError(f"backfill must be an integer >= 0 (frames) or None, got "
                             f"{backfill!r}")
        self.backfill = None if backfill is None else int(backfill)
        self.observers = list(observers)
        self._perception = perception
        self.reset()

    # -- public state --------------------------------------------------------------------------
    @property
    def config(self) -> Config | None:
        """The resolved `Config` of the current video (None before its first frame)."""
        return self.cfg

    @property
    def perception(self):
        """The `jaxwarp.perception.Perception` in use (None until a frame needed one)."""
        return self._perception

    @property
    def needs_solve_first(self) -> bool:
        """Whether every frame must be pushed before the first comes out (full mode)."""
        return self._solver_mode == "full"

    @property
    def needs_frames_again(self) -> bool:
        """Whether `finish()` renders only frames given again (full mode, `keep_frames=False`)."""
        return self._solver_mode == "full" and not self.keep_frames

    def reset(self, n_frames: int | None = None) -> None:
        """Start a new video (of any size; `n_frames`: its length when known): the state goes,
        the models and compiled code stay."""
        if n_frames is not None:
            self.n_frames = int(n_frames)
        self.cfg: Config | None = None
        self.grid: Float[np.ndarray, "R C 2"] | None = None
        self.size: tuple[int, int] | None = None
        self.stats = CorrectorStats()
        self._clock = StageClock()
        self._solver = self._global = None
        self._fir = B.FIRMeshFilter(self.fir_taps) if self.fir_taps is not None else None
        self._pending: dict[int, FrameInfo] = {}
        self._prepared = 0  # frames through the perception stage
        self._filler = None  # the face back-fill (`_intake`), made at the first frame it takes
        self._taken = 0  # frames into `_intake`
        self._finished = False
        self._solver_mode = None if self.method in B.GLOBAL_METHODS else self.mode
        if self._perception is not None:
            self._perception.reset()

    # -- the loop ------------------------------------------------------------------------------
    def push(self, frame: UInt8[np.ndarray, "H W 3"], focal: float, *, faces=None, mask=None,
             lines=None, meta: Any = None) -> list[Corrected]:
        """Correct the next frame; returns the frames whose meshes are out, in order.

        `faces` (`(track_id, x0, y0, x1, y1)` boxes), `mask` ((H, W) bool) and `lines` ((L, 4)
        segments): what is None is perceived. `meta` comes back in the frame's `FrameInfo`.
        """
        if self._finished:
            raise RuntimeError("push() after finish(): call reset() to start a new video")
        out: list[Corrected] = []
        for item in self._intake(FrameInput(frame, focal, faces, mask, lines, meta)):
            p = self._prepare(item)
            out += self._deliver(p, self._step(p))
        return out

    def release(self) -> list[Corrected]:
        """Perceive the frames the face back-fill still holds (`backfill`) and hand them to the
        solver; the frames that come out (full mode: none). `finish()` does this itself: call
        it to stop pushing without solving (every pushed frame has then been perceived)."""
        out: list[Corrected] = []
        for item in self._intake_rest():
            p = self._prepare(item)
            out += self._deliver(p, self._step(p))
        return out

    def finish(self, frames_again: Iterable | None = None) -> Iterator[Corrected]:
        """Yield the frames still held, in order (full mode: all of them, block by block).

        `frames_again`: full mode without `keep_frames`: the frames once more, in order, each a
        frame or a `(frame, meta)` pair (`meta` then replaces the one given to `push`); they are
        rendered as their meshes come out. Without them, full mode yields meshes with
        `frame=None`. Iterate it to the end: the last frames come out only then.
        """
        if self._finished:
            return
        yield from self.release()
        self._finished = True
        self._finishing(frames_again)
        again = iter(frames_again) if frames_again is not None else None
        rest = self._solver.finish() if self._solver is not None else iter(())
        yield from self._drain(rest, again)

    def run(self, frames: Iterable, *, frames_again: Iterable | None = None,
            staged: bool = True, depth: int = 4, threads: int | None = None
            ) -> Iterator[Corrected]:
        """Correct a whole video: every frame pushed, then `finish()`; yields the corrected
        frames in order, exactly as that loop would.

        Args:
            frames: `FrameInput`s, or `(frame, focal)` pairs.
            frames_again: as for `finish` (full mode with `keep_frames=False`).
            staged: run the stages in threads, up to `depth` frames apart: one draws the frames
                from `frames` (a decoder, when the iterable decodes), one perceives them and
                makes their energy data, one solves; rendering and the observers run on the
                caller's thread (`jaxwarp._stages`). In full mode the frames given again are
                drawn in a thread too, and the solve runs ahead of the rendering by up to a
                block. False: the same loop on one thread.
            depth: the frames each queue between two threads holds.
            threads: cap OpenCV's and onnxruntime's thread pools at this many threads, for the
                whole process (`jaxwarp._stages.limit_threads`; None leaves them as they are),
                so that perception beside the solve does not ask for every core.

        An error in any stage is raised here, once, after the frames before it; the threads
        stop. No frames at all is a ValueError. Close the generator (a `with contextlib.closing(...)` block) when leaving it
        early, to stop them at once. After an error, `reset()` before the next video.
        """
        if self._finished:
            raise RuntimeError("run() after finish(): call reset() to start a new video")
        items = (x if isinstance(x, FrameInput) else FrameInput(*x) for x in frames)
        clock = self._clock
        if threads is not None:
            limit_threads(threads)
        if not staged:
            for p in self._prepared_stream(_timed(items, clock, "decode")):
                yield from self._deliver(p, self._step(p))
            if self.stats.frames_in == 0:
                raise ValueError("no frames to correct")
            yield from self.finish(None if frames_again is None else
                                   _timed(frames_again, clock, "frames again"))
            return
        decoded = ahead(items, depth=depth, name="jaxwarp-decode", clock=clock, stage="decode")
        prepared = ahead(self._prepared_stream(decoded), depth=depth, name="jaxwarp-perceive")
        stepped = ahead(prepared, lambda p: (p, self._step(p)), depth=depth,
                        name="jaxwarp-solve")
        try:
            for p, emitted in stepped:
                yield from self._deliver(p, emitted)
        finally:
            stepped.close()
        if self.stats.frames_in == 0:
            raise ValueError("no frames to correct")
        self._finished = True
        self._finishing(frames_again)
        again = rest = None
        try:
            if frames_again is not None:
                again = ahead(frames_again, depth=depth, name="jaxwarp-decode-again",
                              clock=clock, stage="frames again")
            if self._solver is not None:
                block = 2 * self._solver.block_shape() if self.needs_solve_first else depth
                rest = ahead(self._solver.finish(), depth=max(depth, block),
                             name="jaxwarp-solve", clock=clock, stage="solve")
            yield from self._drain(rest if rest is not None else iter(()), again, timed=False)
        finally:
            for it in (rest, again):
                if it is not None:
                    it.close()

    # -- the stages ----------------------------------------------------------------------------
    def _intake(self, item: FrameInput) -> list[FrameInput]:
        """The frames that go on to perception: with a face back-fill, the ones it releases,
        their faces filled in (`backfill`); without, the frame itself."""
        f = self._filler
        if f is None:
            if item.faces is not None or self.method in B.GLOBAL_METHODS:
                return [item]
            frame = check_frame(item.frame, self._taken)
            horizon = self._backfill_horizon(frame.shape)
            if horizon == 0:
                return [item]
            from .perception import FaceBackfill

            f = self._filler = FaceBackfill(self._get_perception().face_tracker, horizon)
            self._filler_size = frame.shape[:2]
        index = self._taken
        self._taken += 1
        if item.faces is not None:
            out = f.skip(item, item.faces)
        else:
            frame = check_frame(item.frame, index, self._filler_size)
            out = f.push(frame, item)
            self._add_face_times(f.timings)
        return _filled(out)

    def _intake_rest(self) -> list[FrameInput]:
        """The frames the back-fill still holds, at the end of the video."""
        return [] if self._filler is None else _filled(self._filler.flush())

    def _add_face_times(self, timings: dict[str, float]) -> None:
        """A face tracker's milliseconds of its last frame, onto the stage clock."""
        self._clock.add("face detection", timings.get("detection", 0.0) / 1e3)
        self._clock.add("face tracking", timings.get("tracking", 0.0) / 1e3)

    def _backfill_horizon(self, shape) -> int:
        if self.backfill is not None:
            return self.backfill
        if self._solver_mode != "full":
            return 0
        return int(min(BACKFILL, max(1, BACKFILL_BYTES // max(1, int(np.prod(shape))))))

    def _prepared_stream(self, items: Iterable[FrameInput]) -> Iterator[_Prepared]:
        """The perception stage of `run`: the frames through the back-fill, then prepared."""
        for x in items:
            for item in self._intake(x):
                yield self._prepare(item)
        for item in self._intake_rest():
            yield self._prepare(item)

    def _prepare(self, item: FrameInput) -> _Prepared:
        """Perception and frame data: checks the frame, perceives what was not given and
        reduces it to the mesh (the stage that runs ahead of the solve)."""
        index = self._prepared
        frame = check_frame(item.frame, index, self.size)
        focal = check_focal(item.focal, f" (frame {index})")
        if self.size is None:
            self._start(*frame.shape[:2])
        H, W = self.size
        where = f" in frame {index}"
        faces, mask, lines = item.faces, item.mask, item.lines
        if faces is not None:
            faces = validate_boxes(faces, H, W, where=where)
        if mask is not None:
            mask = check_mask(mask, H, W, name=f"mask of frame {index}")
        if lines is not None:
            lines = check_lines(lines, where=where)
        fd = None
        if self._global is None:
            t = time.perf_counter()
            faces, mask, lines = self._perceive(frame, faces, mask, lines)
            t1 = time.perf_counter()
            info = FrameInfo(index, focal, faces, lines, meta=item.meta)
            if self._solver_mode == "full":
                fd = compact_frame(self.cfg, focal, faces, mask, lines)
                info.lines = fd.lines  # the record's float32 copy: a long video keeps one
            else:
                fd = frame_data(self.cfg, focal, faces, mask, lines)
            self._clock.add("perception", t1 - t)
            self._clock.add("frame data", time.perf_counter() - t1)
            if self._solver_mode != "full" or self.keep_frames:
                info.source = frame
            if index == 0 and self.precompile and (self._solver_mode != "full"
                                                   or self.n_frames):
                example = fd if self._solver_mode != "full" else frame_data(
                    self.cfg, focal, faces, mask, lines)
                self._solver.precompile(example, background=True)
        else:
            faces = faces or []
            lines = np.zeros((0, 4)) if lines is None else lines
            info = FrameInfo(index, focal, faces, lines, meta=item.meta, source=frame)
        self._prepared += 1
        return _Prepared(frame, info, mask, fd)

    def _step(self, p: _Prepared) -> list:
        """The solve stage: the frame into the solver; what it emits."""
        self.stats.frames_in += 1
        if self._global is not None:
            return []
        self._pending[p.info.index] = p.info
        t = time.perf_counter()
        out = self._solver.push(p.fd)
        if out:
            self._clock.add("solve", time.perf_counter() - t)
        return out

    def _deliver(self, p: _Prepared, emitted: list) -> list[Corrected]:
        """On the caller's thread: the observers see the frame, the emitted frames are
        rendered (a global projection warps this frame)."""
        index = p.info.index
        if index == 0:
            for ob in self.observers:
                ob.started(self)
        for ob in self.observers:
            ob.pushed(index, p.frame, p.info, p.mask)
        if self._global is None:
            return self._out(emitted)
        t = time.perf_counter()
        out = self._global(p.frame, p.info.focal)
        mesh = self._global.mesh(p.info.focal, *self.grid.shape[:2])
        self._clock.add("render", time.perf_counter() - t)
        return [self._emit(Corrected(index, out, mesh, p.info))]

    def _finishing(self, frames_again) -> None:
        if frames_again is not None and not self.needs_frames_again:
            raise ValueError("frames_again is for full mode with keep_frames=False: this "
                             "Corrector holds the frames itself")
        for ob in self.observers:
            ob.finishing(self)

    def _drain(self, rest: Iterator, again: Iterator | None, *,
               timed: bool = True) -> Iterator[Corrected]:
        """What the solver still emits (`rest`, whose solves count as "solve" when `timed`),
        rendered; then the end-of-video checks."""
        while True:
            t = time.perf_counter()
            e = next(rest, None)
            if e is None:
                break
            if timed:
                self._clock.add("solve", time.perf_counter() - t)
            yield from self._out([e], again)
        if self._fir is not None:
            for index, mesh in self._fir.finish():
                yield self._render(index, mesh, again)
        if again is not None and next(again, None) is not None:
            raise ValueError(f"frames_again holds more frames than the {self.stats.frames_in} "
                             f"pushed")
        if self._pending:
            raise RuntimeError(f"the solver returned no mesh for {len(self._pending)} frame(s)")
        self._summarise()
        for ob in self.observers:
            ob.finished(self.stats)

    # -- internals -----------------------------------------------------------------------------
    def _start(self, height: int, width: int) -> None:
        """The first frame of a video: its size fixes the config, the grid and the solver."""
        if self.method in B.GLOBAL_METHODS:
            self._global = B.GlobalWarp(self.method, height, width, **self._global_kw)
            self.grid = uniform_grid(height, width, *_debug_mesh_size(height, width))
            self.size = (height, width)
            return
        cfg = self._config
        if cfg is None:
            cfg = make_config(self.preset, height=height, width=width, **self.overrides)
        elif (cfg.height, cfg.width) != (height, width):
            raise ValueError(f"config is for {cfg.width}x{cfg.height} frames, frame 0 is "
                             f"{width}x{height}")
        self._solver = MeshSolver(cfg, self.mode, self.past, self.lookahead, self.stride,
                                  n_frames=self.n_frames)
        from .render import Renderer  # one per video: it warm-starts from the last frame

        self._renderer = Renderer(height, width)
        self.cfg, self.size = cfg, (height, width)
        self.grid = uniform_grid(height, width, cfg.rows, cfg.cols)

    def _perceive(self, frame, faces, mask, lines):
        """Faces, mask and lines of the frame: those given, the rest perceived."""
        if faces is not None and mask is not None and lines is not None:
            return faces, mask, lines
        p = self._get_perception()
        if faces is None and mask is None and lines is None:
            obs = p.process(frame)
            for k, v in p.timings.items():
                self._clock.add(k.replace("_", " "), v / 1e3)
            H, W = self.size
            return (validate_boxes(obs.faces, H, W), np.asarray(obs.mask, bool),
                    check_lines(obs.lines))
        from .perception import face_region

        clock = self._clock
        if faces is None:
            faces = validate_boxes(p.face_tracker.update(frame), *self.size)
            self._add_face_times(p.face_tracker.timings)
        if mask is None:
            t = time.perf_counter()
            mask = np.asarray(p.segmenter.update(frame, faces=faces), bool)
            clock.add("segmentation", time.perf_counter() - t)
        if lines is None:
            t = time.perf_counter()
            excl = face_region(faces, mask, p.box_scale)
            lines = check_lines(p.line_tracker.update(frame, exclude=excl))
            clock.add("lines", time.perf_counter() - t)
        return faces, mask, lines

    def _get_perception(self):
        """The Perception, built at its first need (the ONNX models load only then)."""
        if self._perception is None:
            from .perception import Perception

            cfg = self.cfg or self._config or make_config(self.preset, height=480, width=640,
                                                           **self.overrides)
            expand = cfg.face_expand
            self._perception = Perception(box_scale=expand)
        return self._perception

    def _out(self, emitted: list, again: Iterator | None = None) -> list[Corrected]:
        """Solver output -> FIR (shih-fir) -> blend and render."""
        recs = []
        for e in emitted:
            info = self._pending[e.index]
            info.similarity, info.error_px = e.similarity, e.error_px
            info.iterations, info.converged = e.iterations, e.converged
            self.stats.converged &= e.converged
            if self._fir is None:
                recs.append(self._render(e.index, e.mesh, again))
                continue
            info.similarity = {}  # the filtered mesh is not the solve's: debug plots fit it
            for index, mesh in self._fir.push(e.index, e.mesh):
                recs.append(self._render(index, mesh, again))
        return recs

    def _render(self, index: int, mesh, again: Iterator | None) -> Corrected:
        info = self._pending.pop(index)
        mesh = np.asarray(mesh, dtype=np.float64)
        if self.strength != 1.0:
            mesh = self.grid + self.strength * (mesh - self.grid)
        frame = info.source
        if frame is None and again is not None:
            got = next(again, None)
            if got is None:
                raise ValueError(f"frames_again ended after {index} frames; "
                                 f"{self.stats.frames_in} were pushed")
            if isinstance(got, tuple):
                got, info.meta = got
            frame = info.source = check_frame(got, index, self.size)
        t = time.perf_counter()
        out = None if frame is None else self._renderer.render(frame, mesh)
        self._clock.add("render", time.perf_counter() - t)
        return self._emit(Corrected(index, out, mesh, info))

    def _emit(self, rec: Corrected) -> Corrected:
        self.stats.frames_out += 1
        for ob in self.observers:
            ob.emitted(rec)
        return rec

    def _summarise(self) -> None:
        s = self.stats
        s.seconds = self._clock.snapshot()
        if self._solver is not None:
            st = self._solver.stats
            s.solves, s.iterations = st.solves, st.iterations
            s.max_error_px, s.compiles = st.max_error_px, st.compiles
            if not s.converged:
                warnings.warn(
                    f"jaxwarp: the mesh solve did not reach its tolerance (estimated vertex "
                    f"error {s.max_error_px:.3g} px); raise max_iters or check the input",
                    RuntimeWarning, stacklevel=3)


def _filled(released) -> list[FrameInput]:
    """The face back-fill's `(item, faces)` pairs as frames to perceive: the faces it found for
    a frame whose faces were to be perceived; a frame given its faces as it came."""
    return [it._replace(faces=faces) if it.faces is None else it for it, faces in released]


def _timed(items: Iterable, clock: StageClock, stage: str) -> Iterator:
    """`items`, with the time spent drawing each one added to `clock` under `stage`."""
    it = iter(items)
    while True:
        t = time.perf_counter()
        try:
            x = next(it)
        except StopIteration:
            return
        clock.add(stage, time.perf_counter() - t)
        yield x


def similarity_arrays(infos: Sequence[FrameInfo], n: int) -> dict[int, np.ndarray]:
    """Per-frame similarities gathered per track: track id -> (n, 4), NaN where it is absent."""
    out: dict[int, np.ndarray] = {}
    for info in infos:
        for tid, row in info.similarity.items():
            if tid not in out:
                out[tid] = np.full((n, 4), np.nan)
            out[tid][info.index] = row
    return out


