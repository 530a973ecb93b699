"""The three stages of a video split across workers (see `_split`), as worker tasks:
`perceive` (a segment's records), `solve` (the joint meshes of the whole video) and `render`
(a segment's piece). Records and meshes go through files in DIR's work folder, which every
worker sees (a cluster's shared storage)."""

from __future__ import annotations

import pickle
from typing import Callable

import numpy as np

from ..pipeline import Observer
from ._files import atomic_file
from ._worker import Task, VideoResult, Worker, task_args

__all__ = ["perceive", "solve", "render", "Records"]

Progress = Callable[[int, int], None] | None


class Records(Observer):
    """Keeps, for the frames a segment owns, the compact record the Corrector hands its solver
    (`compact_frame` of the same focal, faces, mask and lines), and the faces of every frame
    it perceives. Frame numbers are the video's: the segment's first pushed frame is `lo`."""

    def __init__(self, lo: int, keep: tuple[int, int], progress: Progress, total: int):
        self.lo, self.keep = lo, keep
        self.records: list = []
        self.faces: dict[int, list] = {}
        self.cfg = None
        self.progress, self.total = progress, total

    def started(self, corrector) -> None:
        self.cfg = corrector.config

    def pushed(self, index, frame, info, mask) -> None:
        from ..energy import compact_frame

        f = self.lo + index
        self.faces[f] = [tuple(x) for x in info.faces]
        if self.keep[0] <= f < self.keep[1]:
            self.records.append(compact_frame(self.cfg, info.focal, info.faces, mask,
                                              info.lines))
        if self.progress is not None:
            self.progress(index + 1, self.total)


def _open(args):
    from ..cli._focal import focal_schedule
    from ..cli._io import VideoSource
    from ..cli._undistort import make_undistorter

    src = VideoSource(args.input, allow_truncated=args.allow_truncated)
    und = make_undistorter(args, src.width, src.height)
    focal_at, _ = focal_schedule(args, src, und)
    return src, und, focal_at


def _frames(src, lo: int, hi: int, what: str):
    """(index, image, pts) of frames [lo, hi) of the source (the frames before are decoded and
    dropped: the reader cannot seek); an error if the stream ends before hi."""
    from .. import video as V
    from ..cli._signals import check

    got = lo
    for i, (img, pts) in enumerate(src.frames()):
        check()
        if i >= hi:
            break
        if i >= lo:
            got = i + 1
            yield i, img, pts
    if got < hi:
        raise V.VideoError(f"{src.path}: the stream ended at frame {got} while {what} frames "
                           f"{lo}-{hi - 1}; the container declares {src.n} (a truncated video "
                           f"cannot be split: run it without --split)")


def _save(path: str, obj) -> None:
    with atomic_file(path, "wb") as fh:
        pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL)


def perceive(worker: Worker, task: Task, progress: Progress) -> VideoResult:
    """Perceive frames [lo, hi) through the worker's Corrector; save the records of [keep)."""
    from ..cli._signals import Checkpoints

    args = task_args(task)
    src, und, focal_at = _open(args)
    lo, hi = task.frames
    rec = Records(lo, task.keep, progress, hi - lo)
    c = worker.corrector(args, None, [rec, Checkpoints()], purpose="perceive")
    for i, img, _ in _frames(src, lo, hi, "perceiving"):
        c.push(und(img) if und is not None else img, focal_at(i))
    c.release()  # the frames the face back-fill holds, perceived
    c.reset()  # the Corrector's own copy of the records goes
    _save(task.output, {"cfg": rec.cfg, "emit": task.keep, "records": rec.records,
                        "faces": rec.faces})
    return VideoResult(task.key, task.input, task.output, frames_in=hi - lo,
                       video_fps=float(src.fps))


def solve(worker: Worker, task: Task, progress: Progress) -> VideoResult:
    """Join the segments' records and solve them as one video: `MeshSolver` in full mode, as
    the Corrector of `jaxwarp correct` does; save the meshes (after the strength blend) for
    the render stage."""
    from ..solve import MeshSolver
    from ._split import join_records
    from ._tally import face_displacement

    parts = []
    for p in task.parts:
        with open(p, "rb") as fh:
            parts.append(pickle.load(fh))
    records, faces = join_records(parts)
    cfg, n = parts[0]["cfg"], len(records)
    solver = MeshSolver(cfg, "full", n_frames=n)
    for r in records:
        solver.push(r)
    grid = solver.grid
    strength = float(task.options.get("strength", 1.0))
    meshes = np.empty((n, *grid.shape), np.float64)
    total = disp_n = 0.0
    for e in solver.finish():
        mesh = np.asarray(e.mesh, np.float64)
        if strength != 1.0:  # the Corrector's blend toward the identity
            mesh = grid + strength * (mesh - grid)
        meshes[e.index] = mesh
        s, c = face_displacement(mesh, grid, faces[e.index])
        total, disp_n = total + s, disp_n + c
        if progress is not None:
            progress(e.index + 1, n)
    st = solver.stats
    with atomic_file(task.output, "wb") as fh:
        np.save(fh, meshes)
    return VideoResult(
        task.key, task.input, task.output, frames_in=n,
        faces_seen=len({int(f[0]) for fs in faces for f in fs}),
        face_displacement_px=total / disp_n if disp_n else 0.0,
        warnings=[] if st.converged else ["the solver did not fully converge"])


def render(worker: Worker, task: Task, progress: Progress) -> VideoResult:
    """Render frames [a, b) with the joint meshes into the segment's piece (no audio: the join
    copies the source's)."""
    from ..cli._io import Meta, Sink
    from ..pipeline import Corrected, FrameInfo
    from ..render import Renderer

    args = task_args(task, no_audio=True, side_by_side=None)
    src, und, focal_at = _open(args)
    a, b = task.frames
    meshes = np.load(task.meshes, mmap_mode="r")
    renderer = Renderer(src.height, src.width)
    sink = Sink(task.output, src, args)
    try:
        for i, img, pts in _frames(src, a, b, "rendering"):
            frame = und(img) if und is not None else img
            mesh = np.asarray(meshes[i])
            info = FrameInfo(i, focal_at(i), [], np.zeros((0, 4)), meta=Meta(pts, None))
            sink.write(Corrected(i, renderer.render(frame, mesh), mesh, info))
            if progress is not None:
                progress(i - a + 1, b - a)
        sink.close()
    except BaseException:
        sink.abort()
        raise
    return VideoResult(task.key, task.input, task.output, frames_out=b - a,
                       video_fps=float(src.fps))
