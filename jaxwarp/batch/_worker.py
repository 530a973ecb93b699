"""A batch worker: one long-lived object per process (or Ray actor) that corrects video after
video, keeping its models and compiled solver warm.

Every video goes through one seam, `VideoJob.run(corrector, task)`. Today it runs the `correct`
command's own code path in-process (`jaxwarp.cli`: its source, its core, its sinks and its
`_run_full` / `_run_stream` loops), with the sink and the core extended only to record what the
report needs. When `jaxwarp.Corrector` lands, `CLICorrector` becomes a `Corrector` and the body
of `VideoJob.run` a loop of `corrector.push(frame, focal)` / `finish()` with `reset()` between
videos; nothing else in the batch changes.
"""

from __future__ import annotations

import argparse
import logging
import os
import socket
import time
import traceback
import warnings
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

__all__ = ["Task", "VideoResult", "VideoJob", "CLICorrector", "Worker", "configure_process",
           "face_displacement"]


@dataclass(frozen=True)
class Task:
    """What a worker runs: one video, or frames [emit) of one, decoded over [decode).

    Attributes:
        key: the job's key (its output relative to DIR).
        input: the video to read.
        output: where to write (the video; for a segment, its piece).
        options: the `correct` flags (a dict of the parsed arguments), CSV overrides applied.
        meshes: where to save the emitted frames' meshes (.npy, float32 (n, rows, cols, 2)), or
            None.
        decode: a segment's frames [lo, hi) to decode and solve; None: the whole video.
        emit: a segment's frames [a, b) to write (inside decode).
        segment: the segment's number, or None.
    """

    key: str
    input: str
    output: str
    options: dict
    meshes: str | None = None
    decode: tuple[int, int] | None = None
    emit: tuple[int, int] | None = None
    segment: int | None = None


@dataclass
class VideoResult:
    """One task's outcome, as the report and the manifest keep it (see `_report.COLUMNS`)."""

    key: str
    input: str
    output: str
    status: str = "done"
    error: str | None = None
    reason: str | None = None
    frames_in: int | None = None
    frames_out: int | None = None
    video_fps: float | None = None
    fps: float | None = None
    wall_s: float | None = None
    faces_seen: int | None = None
    face_displacement_px: float | None = None
    face_samples: int = 0
    segments: int = 1
    worker: str | None = None
    engine: str | None = None
    warnings: list = field(default_factory=list)
    meshes: str | None = None
    segment: int | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def configure_process(cache_dir: str | None = None) -> None:
    """Set up a worker process before JAX compiles anything: the persistent compile cache (so
    that a new worker loads the solver another one compiled), and no GPU memory preallocation
    (workers may share a GPU)."""
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    # FFmpeg's messages about a broken input are in the error the worker reports; printed too,
    # they would only break the progress bars.
    lg = logging.getLogger("libav")
    lg.addHandler(logging.NullHandler())
    lg.propagate = False
    if not cache_dir:
        return
    try:
        os.makedirs(cache_dir, exist_ok=True)
        import jax

        jax.config.update("jax_compilation_cache_dir", cache_dir)
    except (OSError, AttributeError):  # a read-only cache folder: compile in memory only
        pass


def face_displacement(mesh: np.ndarray, height: int, width: int, faces) -> tuple[float, int]:
    """(sum, count) of |mesh - grid| sampled bilinearly at 5 x 5 points in each face box.

    `mesh` is (rows, cols, 2) output positions of the uniform grid over [0, W] x [0, H]; `faces`
    are (track_id, x0, y0, x1, y1) boxes.
    """
    from ..projection import uniform_grid

    rows, cols = mesh.shape[:2]
    disp = np.asarray(mesh, np.float64) - uniform_grid(height, width, rows, cols)
    total, count = 0.0, 0
    t = (np.arange(5) + 0.5) / 5
    for f in faces or ():
        x0, y0, x1, y1 = (float(v) for v in f[1:5])
        xs = np.clip(x0 + (x1 - x0) * t, 0, width)
        ys = np.clip(y0 + (y1 - y0) * t, 0, height)
        gx, gy = np.meshgrid(xs / width * (cols - 1), ys / height * (rows - 1))
        c0 = np.clip(np.floor(gx).astype(int), 0, cols - 2)
        r0 = np.clip(np.floor(gy).astype(int), 0, rows - 2)
        fx, fy = (gx - c0)[..., None], (gy - r0)[..., None]
        d = ((1 - fx) * (1 - fy) * disp[r0, c0] + fx * (1 - fy) * disp[r0, c0 + 1]
             + (1 - fx) * fy * disp[r0 + 1, c0] + fx * fy * disp[r0 + 1, c0 + 1])
        total += float(np.linalg.norm(d, axis=-1).sum())
        count += d.shape[0] * d.shape[1]
    return total, count


class _Stats:
    """What the report needs, gathered as frames are written."""

    def __init__(self, emit, want_meshes: bool, progress, total: int):
        self.emit = emit
        self.written = 0
        self.step = 0  # frames decoded, over all passes
        self.disp_sum, self.disp_n = 0.0, 0
        self.meshes: list | None = [] if want_meshes else None
        self.progress = progress
        self.total = total

    def wanted(self, index: int) -> bool:
        return self.emit is None or self.emit[0] <= index < self.emit[1]


class CLICorrector:
    """The worker's long-lived correction state until `jaxwarp.Corrector` lands.

    The models (ONNX sessions) and the compiled solver live in the process (the models' session
    cache and JAX's compile cache); this object loads the models once, at start-up, and gives
    each video a fresh `Perception` (fresh trackers, the same sessions), so results do not
    depend on the order of the videos.
    """

    def __init__(self):
        from ..perception import Perception

        self._make = Perception
        self._make()  # loads the detector and segmenter sessions now, not in the first video

    def reset(self) -> None:
        """Between videos: nothing to forget; every video gets new trackers."""

    def perception(self):
        return self._make()


class VideoJob:
    """The seam: correct one task's video with a worker's long-lived corrector."""

    @staticmethod
    def run(corrector: CLICorrector, task: Task,
            progress: Callable[[int, int], None] | None = None) -> VideoResult:
        """Correct `task` and return its result; raises on failure (`Worker.run` reports it)."""
        from .. import baselines as B
        from .. import cli
        from .. import video as V

        class Source(cli._VideoSource):
            """The input, or frames [lo, hi) of it, counting what is decoded."""

            def __init__(self, path, decode):
                super().__init__(path)
                self.declared = self.n
                self.lo, self.hi = decode if decode is not None else (0, self.n)
                self.n = self.hi - self.lo
                self.decoded = 0

            def frames(self):
                count = 0
                for i, got in enumerate(super().frames()):
                    if i >= self.hi:
                        break
                    if i >= self.lo:
                        count += 1
                        self.decoded = max(self.decoded, count)
                        st.step += 1
                        if st.progress is not None:
                            st.progress(st.step, st.total)
                        yield got

        class Core(cli._Core):
            """The CLI's core with the worker's perception; remembers each frame's faces."""

            def __init__(self, height, width, args):
                super().__init__(height, width, args, need_perception=False)
                self.perception = corrector.perception()
                self.faces_at: dict[int, list] = {}
                self.first_seen: dict[int, int] = {}

            def observe(self, item):
                super().observe(item)
                self.faces_at[item.index] = list(item.faces)
                for f in item.faces:
                    self.first_seen.setdefault(int(f[0]), item.index)

        class Sink(cli._Sink):
            """The CLI's sink, writing only the emitted frames and recording the report's
            numbers (and the meshes, when asked)."""

            core = None

            def write(self, item):
                faces = self.core.faces_at.pop(item.index, None) if self.core else None
                if not st.wanted(item.index + lo):
                    return
                super().write(item)
                st.written += 1
                if faces and item.mesh is not None:
                    s, c = face_displacement(item.mesh, src.height, src.width, faces)
                    st.disp_sum += s
                    st.disp_n += c
                if st.meshes is not None and item.mesh is not None:
                    st.meshes.append(np.asarray(item.mesh, np.float32))

        t0 = time.perf_counter()
        corrector.reset()
        o = dict(task.options)
        o.update(input=task.input, output=task.output, quiet=True, debug=None)
        if task.decode is not None:
            o["no_audio"] = True  # a segment's piece; the join copies the audio
        args = argparse.Namespace(**o)
        inp, out = task.input, task.output
        if V.is_image_path(inp):
            raise cli.CLIError(f"{inp} is a photo; `jaxwarp batch` corrects videos (use "
                               f"`jaxwarp correct` for a photo)")
        cli._check_paths(inp, out)
        src = Source(inp, task.decode)
        lo = src.lo
        if src.info.frame_count == 0:
            raise cli.CLIError(f"{inp} has no video frames")
        und = cli._make_undistorter(args, src.width, src.height)
        focal_at, _ = cli._focal_schedule(args, src, und)
        method = args.method
        passes = 2 if method == "ours" and args.mode == "full" else 1  # full: analyse, render
        st = _Stats(task.emit, task.meshes is not None, progress, passes * src.n)
        core = None
        sink = Sink(out, src, args)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                if method in B.GLOBAL_METHODS:
                    proc, mode = cli.GlobalProcessor(method, src.height, src.width, args), None
                else:
                    core = Core(src.height, src.width, args)
                    sink.core = core
                    mode = "per_frame" if method in ("shih", "shih-fir") else args.mode
                    taps = (args.fir_taps or B.DEFAULT_FIR_TAPS) if method == "shih-fir" else None
                    proc = None if mode == "full" else cli.StreamingProcessor(core, mode, args, taps)
                if mode == "full":
                    cli._run_full(core, src, sink, args, focal_at, und, None)
                else:
                    cli._run_stream(proc, src, sink, args, focal_at, und, None)
            if src.decoded < src.n:
                where = (f"frames {src.lo}-{src.hi - 1}" if task.decode is not None
                         else "the frames")
                raise V.VideoError(f"{inp} is truncated or damaged: decoded {src.lo + src.decoded}"
                                   f" of {where} the container declares ({src.declared})")
            sink.close()
        except BaseException:
            sink.abort()
            raise
        mesh_path = None
        if st.meshes is not None:
            mesh_path = _save_meshes(task.meshes, st.meshes)
        wall = time.perf_counter() - t0
        faces_seen = None
        if core is not None:
            a = (task.emit[0] if task.emit else 0) - lo
            b = (task.emit[1] if task.emit else src.hi) - lo
            # tracks that start in the emitted frames (a segment's first frame continues the
            # tracks of the one before)
            faces_seen = sum(1 for i in core.first_seen.values()
                             if a <= i < b and (i > 0 or lo == 0))
        msgs = sorted({" ".join(str(w.message).split()) for w in caught})
        return VideoResult(
            key=task.key, input=inp, output=out, frames_in=src.decoded, frames_out=st.written,
            video_fps=float(src.fps), fps=st.written / wall if wall > 0 else None, wall_s=wall,
            faces_seen=faces_seen,
            face_displacement_px=(st.disp_sum / st.disp_n) if st.disp_n else
            (0.0 if core is not None else None),
            face_samples=st.disp_n, warnings=msgs, meshes=mesh_path, segment=task.segment)


def _save_meshes(path: str, meshes: list) -> str:
    """Save meshes as one .npy, atomically."""
    import tempfile

    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp", dir=d)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.save(fh, np.stack(meshes) if meshes else np.zeros((0, 0, 0, 2), np.float32))
        os.replace(tmp, path)
    except BaseException:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise
    return path


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


class Worker:
    """One batch worker: a process (local engine) or a Ray actor (Ray engine) that holds its
    corrector, models and compiled solver from video to video."""

    def __init__(self, name: str, engine: str, cache_dir: str | None = None):
        configure_process(cache_dir)
        self.name = f"{name}@{socket.gethostname()}:{os.getpid()}"
        self.engine = engine
        self.corrector = CLICorrector()

    def run(self, task: Task, progress: Callable[[int, int], None] | None = None) -> VideoResult:
        """Run one task; a failure becomes a failed result with its reason (one line)."""
        from .. import cli
        from .. import video as V

        t0 = time.perf_counter()
        if task.output:
            try:
                os.makedirs(os.path.dirname(task.output), exist_ok=True)
            except OSError as exc:
                return self._failed(task, f"cannot write {task.output}: {exc.strerror or exc}",
                                    t0)
        try:
            res = VideoJob.run(self.corrector, task, progress)
        except (cli.CLIError, V.VideoError) as exc:
            return self._failed(task, _one_line(exc), t0)
        except (ValueError, TypeError, OSError) as exc:
            return self._failed(task, f"{type(exc).__name__}: {_one_line(exc)}", t0)
        except Exception as exc:  # a bug or an exotic codec error: report it, keep the worker
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            return self._failed(task, f"internal error {type(exc).__name__}: {_one_line(exc)} "
                                      f"({os.path.basename(tb.filename)}:{tb.lineno})", t0)
        res.worker, res.engine = self.name, self.engine
        return res

    def _failed(self, task: Task, error: str, t0: float) -> VideoResult:
        return VideoResult(key=task.key, input=task.input, output=task.output, status="failed",
                           error=error, wall_s=time.perf_counter() - t0, worker=self.name,
                           engine=self.engine, segment=task.segment)
