"""A batch worker: one long-lived object per process (local engine) or Ray actor (Ray engine)
that corrects video after video.

It keeps one `jaxwarp.Corrector` per set of correction settings (usually one) and calls
`reset(n_frames=...)` between videos, so that the models stay loaded and the compiled solves
warm. A whole video goes through the loop of `jaxwarp correct` itself
(`jaxwarp.cli._correct.correct_one`: the same source, undistortion, focal schedule, sink and
two passes); the report's numbers come from the Corrector's records (`Tally`). The three stages
of a video split across workers are in `_stages`.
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

__all__ = ["Task", "VideoResult", "Worker", "configure_process", "KINDS"]

KINDS = ("video", "perceive", "solve", "render")
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Task:
    """What a worker runs.

    Attributes:
        kind: "video" (a whole video), or a stage of a split video: "perceive", "solve",
            "render" (see `_split`).
        key: the job's key (its output relative to DIR).
        input: the video to read.
        output: video: the output; perceive: its records file; solve: the meshes file; render:
            the segment's piece.
        options: the correction flags (the parsed arguments of `jaxwarp batch` that are not the
            batch's own), with the job's CSV overrides.
        meshes: video: where to save the emitted meshes (--save-meshes), or None; render: the
            joint meshes file.
        frames: perceive: the frames [lo, hi) to perceive; render: the frames [a, b) to render.
        keep: perceive: the frames [a, b) whose records are kept.
        parts: solve: the segments' records files, in order.
        segment: the segment's number (None for a whole video).
    """

    kind: str
    key: str
    input: str
    output: str
    options: dict
    meshes: str | None = None
    frames: tuple[int, int] | None = None
    keep: tuple[int, int] | None = None
    parts: tuple[str, ...] = ()
    segment: int | None = None


@dataclass
class VideoResult:
    """One task's outcome; a video's is a row of the report (see `_report.COLUMNS`)."""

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
    segments: int = 1
    worker: str | None = None
    engine: str | None = None
    warnings: list = field(default_factory=list)
    meshes: str | None = None
    segment: int | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def configure_process() -> None:
    """Set up a worker process before JAX starts: no GPU memory preallocation (workers may
    share a GPU), and FFmpeg's own messages about a broken input kept out of the progress bars
    (the worker reports the error)."""
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    lg = logging.getLogger("libav")
    lg.addHandler(logging.NullHandler())
    lg.propagate = False


def task_args(task: Task, **changes) -> argparse.Namespace:
    """The `correct` arguments of a task: its options, its input and output, quiet."""
    o = {"fps": 30.0, "debug": None, "debug_every": None, "side_by_side": None, **task.options}
    o.update(input=task.input, output=task.output, quiet=True, **changes)
    return argparse.Namespace(**o)


# the settings that make one Corrector (make_corrector's arguments)
_CORRECTOR_KEYS = ("preset", "mode", "past", "lookahead", "stride", "method", "strength",
                   "fir_taps", "fit", "pannini_d", "zorin_barr_lambda", "set", "backfill")


def _frozen(v):
    if isinstance(v, dict):
        return tuple(sorted((k, _frozen(x)) for k, x in v.items()))
    if isinstance(v, (list, tuple)):
        return tuple(_frozen(x) for x in v)
    return v


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


class Worker:
    """One batch worker; `run(task)` never raises for a task's own failure (it becomes a failed
    result with its reason), only for an interruption."""

    def __init__(self, name: str, engine: str, cores: int | None = None):
        configure_process()
        import numpy as np

        from .._stages import limit_threads
        from ..perception import Perception
        from ..video import set_codec_threads

        self.name = f"{name}@{socket.gethostname()}:{os.getpid()}"
        self.engine = engine
        self._correctors: dict = {}
        # `cores`: this worker's share of the machine (None: the cores it may run on). The
        # staged loop gives OpenCV and onnxruntime half of it beside the solve, as `jaxwarp
        # correct` gives them half the machine's; capped now, so the sessions below fit it.
        share = cores or len(os.sched_getaffinity(0))
        self.threads = max(1, int(share) // 2)
        limit_threads(self.threads)
        # and the decoder and encoder as many threads as the worker has cores, not one per
        # core of the machine (bench/RESULTS.md section 9)
        set_codec_threads(max(1, int(share)))
        # the detector's and segmenter's sessions are made once per process: load them now, not
        # in the first video
        Perception().process(np.zeros((64, 64, 3), np.uint8))

    def corrector(self, args, n_frames: int | None, observers, *, purpose: str = "video"):
        """This worker's Corrector for the settings of `args`, started on a new video of
        `n_frames` frames (None: unknown) with these observers."""
        from ..cli._correct import make_corrector

        key = (purpose,) + tuple(_frozen(getattr(args, k, None)) for k in _CORRECTOR_KEYS)
        c = self._correctors.get(key)
        if c is None:
            c = self._correctors[key] = make_corrector(args, keep_frames=False,
                                                       n_frames=n_frames)
            c.precompile = purpose == "video"
        if n_frames is None:
            c.n_frames = None  # reset(None) would keep the last video's length
        c.reset(n_frames=n_frames)
        c.observers = list(observers)
        return c

    def run(self, task: Task, progress: Progress | None = None) -> VideoResult:
        """Run one task; a failure becomes a failed result with its reason (one line)."""
        from .. import video as V
        from ..cli import CLIError
        from . import _stages

        t0 = time.perf_counter()
        try:
            os.makedirs(os.path.dirname(task.output), exist_ok=True)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                if task.kind == "video":
                    res = self._video(task, progress)
                elif task.kind in ("perceive", "solve", "render"):
                    res = getattr(_stages, task.kind)(self, task, progress)
                else:
                    raise ValueError(f"unknown task kind {task.kind!r}")
            res.warnings = sorted(set(res.warnings) | {_one_line(w.message) for w in caught})
        except (CLIError, V.VideoError) as exc:
            return self._failed(task, _one_line(exc), t0)
        except (ValueError, TypeError, OSError) as exc:
            return self._failed(task, f"{type(exc).__name__}: {_one_line(exc)}", t0)
        except Exception as exc:  # a bug or an exotic codec error: report it, keep the worker
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            return self._failed(task, f"internal error {type(exc).__name__}: {_one_line(exc)} "
                                      f"({os.path.basename(tb.filename)}:{tb.lineno})", t0)
        res.wall_s = time.perf_counter() - t0
        if res.frames_out:
            res.fps = res.frames_out / res.wall_s
        res.worker, res.engine, res.segment = self.name, self.engine, task.segment
        return res

    def _video(self, task: Task, progress: Progress | None) -> VideoResult:
        """A whole video, through `jaxwarp correct`'s own loop."""
        from .. import video as V
        from ..cli import CLIError
        from ..cli._correct import correct_one
        from ..cli._focal import focal_schedule
        from ..cli._io import check_paths, open_source
        from ..cli._signals import Checkpoints
        from ..cli._undistort import make_undistorter
        from ._tally import Tally, save_meshes

        args = task_args(task)
        if V.is_image_path(args.input):
            raise CLIError(f"{args.input} is a photo; `jaxwarp batch` corrects videos (use "
                           f"`jaxwarp correct` for a photo)")
        check_paths(args.input, args.output)
        src = open_source(args)
        und = make_undistorter(args, src.width, src.height)
        focal_at, _ = focal_schedule(args, src, und)
        tally = Tally(src.n, progress, keep_meshes=task.meshes is not None)
        c = self.corrector(args, src.n or None, [tally, Checkpoints()])
        correct_one(c, src, args.output, args, und, focal_at, threads=self.threads)
        st = c.stats
        meshes = save_meshes(task.meshes, tally.meshes) if task.meshes else None
        return VideoResult(
            key=task.key, input=task.input, output=task.output, frames_in=st.frames_in,
            frames_out=st.frames_out, video_fps=float(src.fps),
            faces_seen=len(tally.tracks) if c.config is not None else None,
            face_displacement_px=tally.mean_displacement, meshes=meshes,
            warnings=[] if st.converged else ["the solver did not fully converge"])

    def _failed(self, task: Task, error: str, t0: float) -> VideoResult:
        return VideoResult(key=task.key, input=task.input, output=task.output, status="failed",
                           error=error, wall_s=time.perf_counter() - t0, worker=self.name,
                           engine=self.engine, segment=task.segment)
