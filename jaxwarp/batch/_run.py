"""The batch scheduler: the one code path both engines run.

jobs -> (manifest: skip what is done) -> tasks (a video, or its segments) -> a pool's slots ->
results -> manifest, report, progress. Ctrl-C (or SIGTERM) stops the workers, removes the
partial files of the videos in flight and keeps everything finished.
"""

from __future__ import annotations

import datetime
import glob
import os
import shutil
import signal
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass, field

from ._jobs import BatchError, Job, job_settings, settings_hash
from ._manifest import Manifest
from ._report import write_report
from ._segments import align_for, join_meshes, join_pieces, plan_segments
from ._worker import Task, VideoResult

__all__ = ["BatchConfig", "run_batch", "check_out_dir", "partial_files", "make_pool"]

WORK_DIR = ".jaxwarp-batch"  # inside DIR: segment pieces while a split video is in flight
START_TIMEOUT_S = 300.0  # the longest wait for the first worker to be ready


@dataclass
class BatchConfig:
    """How a batch runs (not what it computes, except `split`/`warmup`, which are settings).

    Attributes:
        out_dir: DIR.
        engine: "local" or "ray". workers: slots (None: one per core, or per GPU on Ray).
        ray_address: None for a local Ray instance, else the cluster's address.
        redo: run every job, whatever the manifest says.
        split: segment length in frames for long videos (0: never split).
        warmup: frames each segment solves before its first (see `_segments`).
        save_meshes: write each output's meshes to OUTPUT.meshes.npy.
        cache_dir: JAX's persistent compile cache for the workers (None: none).
        quiet: no progress bars or summary line.
        pin: give each local worker (and each actor of a local Ray instance) its own cores.
    """

    out_dir: str
    engine: str = "local"
    workers: int | None = None
    ray_address: str | None = None
    redo: bool = False
    split: int = 0
    warmup: int = 128
    save_meshes: bool = False
    cache_dir: str | None = None
    quiet: bool = False
    pin: bool = False
    extra: dict = field(default_factory=dict)


def check_out_dir(path: str) -> str:
    """Create DIR and prove it writable, or raise `BatchError` (before any work starts)."""
    path = os.path.abspath(path)
    try:
        os.makedirs(path, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".jaxwarp-write-test-", dir=path)
        os.close(fd)
        os.remove(probe)
    except OSError as exc:
        raise BatchError(f"cannot write to the output folder {path}: "
                         f"{exc.strerror or exc}") from None
    return path


def partial_files(output: str) -> list[str]:
    """The temporary files a writer of `output` (and of its side-by-side video and meshes) may
    leave: `.NAME.partial-*.EXT` (jaxwarp.video.partial_path) and `.NAME*.tmp`."""
    d, name = os.path.split(output)
    stem, ext = os.path.splitext(name)
    pats = [f".{glob.escape(stem)}.partial-*{glob.escape(ext)}",
            f".{glob.escape(stem)}_side_by_side.partial-*{glob.escape(ext)}",
            f".{glob.escape(name)}.meshes.npy.*.tmp"]
    out = []
    for p in pats:
        out += glob.glob(os.path.join(glob.escape(d), p))
    return out


def _sweep(paths) -> None:
    for p in paths:
        try:
            os.remove(p)
        except OSError:
            pass


def make_pool(cfg: BatchConfig):
    if cfg.engine == "ray":
        from ._ray import RayPool

        return RayPool(cfg.ray_address, cfg.workers, cfg.cache_dir, pin=cfg.pin)
    from ._pool import LocalPool

    n = cfg.workers or len(os.sched_getaffinity(0))
    return LocalPool(n, cfg.cache_dir, pin=cfg.pin)


@dataclass
class _Plan:
    job: Job
    sha256: str | None
    settings: dict
    digest: str
    reason: str
    tasks: list
    results: dict = field(default_factory=dict)  # segment -> VideoResult
    started: float | None = None


def _row(job: Job, status: str, **kw) -> dict:
    return {"input": job.input, "output": job.output or None, "status": status, **kw}


def _meshes_path(output: str) -> str:
    return output + ".meshes.npy"


def _plan_job(job: Job, options: dict, cfg: BatchConfig, d, settings, digest) -> _Plan:
    opts = {**options, **job.overrides}
    if any(k in job.overrides for k in ("fov", "focal_px", "focal_35mm")):
        for k in ("fov", "focal_px", "focal_35mm"):
            opts[k] = job.overrides.get(k)
    meshes = _meshes_path(job.output) if cfg.save_meshes else None
    whole = [Task(job.key, job.input, job.output, opts, meshes)]
    plan = _Plan(job, d.sha256, settings, digest, d.reason, whole)
    if cfg.split <= 0:
        return plan
    from .. import video as V

    try:
        n = V.probe(job.input).frame_count
    except V.VideoError:
        return plan  # the worker reports it
    align, margin = align_for(opts)
    segs = plan_segments(n, cfg.split, cfg.warmup, align, margin)
    if len(segs) == 1:
        return plan
    work = os.path.join(cfg.out_dir, WORK_DIR)
    os.makedirs(work, exist_ok=True)
    ext = os.path.splitext(job.output)[1]
    safe = job.key.replace("/", "__")
    plan.tasks = [Task(job.key, job.input, os.path.join(work, f"{safe}.{s.index:04d}{ext}"),
                       opts, None if meshes is None else
                       os.path.join(work, f"{safe}.{s.index:04d}.meshes.npy"),
                       decode=s.decode, emit=s.emit, segment=s.index) for s in segs]
    return plan


def _join(plan: _Plan) -> VideoResult:
    """One result from a split video's segments (all done): the pieces joined into the output."""
    rs = [plan.results[k] for k in sorted(plan.results)]
    job, o = plan.job, plan.tasks[0].options
    n = join_pieces([r.output for r in rs], job.input, job.output,
                    copy_audio=not o.get("no_audio"), crf=o.get("crf", 18),
                    preset=o.get("x264_preset", "medium"))
    meshes = None
    if all(r.meshes for r in rs):
        meshes = join_meshes([r.meshes for r in rs], _meshes_path(job.output))
    wall = time.perf_counter() - plan.started if plan.started else sum(r.wall_s or 0 for r in rs)
    samples = sum(r.face_samples for r in rs)
    disp = [r.face_displacement_px for r in rs if r.face_displacement_px is not None]
    return VideoResult(
        key=job.key, input=job.input, output=job.output,
        frames_in=sum((t.emit[1] - t.emit[0]) for t in plan.tasks),
        frames_out=n, video_fps=rs[0].video_fps, fps=n / wall if wall > 0 else None,
        wall_s=wall, faces_seen=(sum(r.faces_seen or 0 for r in rs)
                                 if any(r.faces_seen is not None for r in rs) else None),
        face_displacement_px=(sum((r.face_displacement_px or 0) * r.face_samples for r in rs)
                              / samples if samples else (0.0 if disp else None)),
        face_samples=samples, segments=len(rs),
        worker="; ".join(r.worker or "" for r in rs), engine=rs[0].engine,
        warnings=sorted({w for r in rs for w in r.warnings}), meshes=meshes)


class _Bars:
    """Progress: one bar for the videos, one per worker for its current video's frames."""

    def __init__(self, total: int, slots: int, quiet: bool):
        self.quiet = quiet
        self.videos = self.slots = None
        if quiet:
            return
        from tqdm import tqdm

        self.videos = tqdm(total=total, desc="videos", unit="video", position=0,
                           file=sys.stderr, dynamic_ncols=True)
        self.slots = [tqdm(total=0, desc=f"worker {s}", unit="frame", position=s + 1,
                           leave=False, file=sys.stderr, dynamic_ncols=True, bar_format=
                           "{desc} {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{rate_fmt}]")
                      for s in range(slots)]

    def start(self, slot: int, task: Task) -> None:
        if self.slots:
            b = self.slots[slot]
            name = task.key if task.segment is None else f"{task.key} #{task.segment}"
            b.reset(total=0)
            b.set_description_str(f"worker {slot}: {name}", refresh=False)

    def frames(self, slot: int, done: int, total: int) -> None:
        if self.slots:
            b = self.slots[slot]
            b.total = total
            b.n = done
            b.refresh()

    def video_done(self) -> None:
        if self.videos:
            self.videos.update(1)

    def close(self) -> None:
        for b in (self.slots or []):
            b.close()
        if self.videos:
            self.videos.close()


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_batch(jobs: list[Job], options: dict, cfg: BatchConfig, *, pool_factory=None) -> int:
    """Run a batch; returns the exit status (0 all done or skipped, 1 any failed, 130
    interrupted). Raises `BatchError` for a problem found before any work starts."""
    t_start = time.perf_counter()
    started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    cfg.out_dir = check_out_dir(cfg.out_dir)
    try:
        manifest = Manifest(cfg.out_dir)
        manifest.compact()  # what a killed batch left in the log
    except (ValueError, OSError) as exc:
        raise BatchError(str(exc)) from None
    extra = {"split": cfg.split, "warmup": cfg.warmup if cfg.split else None, **cfg.extra}
    rows: dict[str, dict] = {}
    plans: list[_Plan] = []
    for job in jobs:
        if job.error is not None:
            rows[job.key] = _row(job, "failed", error=job.error)
            continue
        _sweep(partial_files(job.output))  # left by a killed earlier run
        settings = job_settings(options, job, extra)
        digest = settings_hash(settings)
        needed = (_meshes_path(job.output),) if cfg.save_meshes else ()
        try:
            d = manifest.decide(job, digest, redo=cfg.redo, also_needed=needed)
        except OSError as exc:
            rows[job.key] = _row(job, "failed",
                                 error=f"cannot read {job.input}: {exc.strerror or exc}")
            continue
        if not d.run:
            earlier = manifest.result_of(job.key) or {}
            rows[job.key] = {**earlier, **_row(job, "skipped", reason="done before")}
            continue
        plans.append(_plan_job(job, options, cfg, d, settings, digest))
    pool = None
    bars = None
    interrupted = False
    engine = cfg.engine
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        if plans:
            pool = (pool_factory or make_pool)(cfg)
            engine = pool.engine
            bars = _Bars(len(plans), pool.size, cfg.quiet)
            _drive(pool, plans, manifest, rows, bars)
    except BatchError as exc:  # a worker could not start: report what is done, then say so
        for p in plans:
            if p.job.key not in rows:
                rows[p.job.key] = _row(p.job, "failed", reason=p.reason, error=str(exc))
        write_report(cfg.out_dir, [rows[j.key] for j in jobs if j.key in rows],
                     {"engine": engine, "out_dir": cfg.out_dir, "started": started,
                      "error": str(exc)})
        raise
    except KeyboardInterrupt:
        interrupted = True
        if pool is not None:
            busy = pool.busy()
            pool.interrupt()
            for t in busy.values():
                _sweep(partial_files(t.output))
        for p in plans:
            if p.job.key not in rows:
                rows[p.job.key] = _row(p.job, "interrupted", reason=p.reason)
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if bars is not None:
            bars.close()
        if pool is not None and not interrupted:
            pool.close()
        shutil.rmtree(os.path.join(cfg.out_dir, WORK_DIR), ignore_errors=True)
        manifest.compact()
    ordered = [rows[j.key] for j in jobs if j.key in rows]
    wall = time.perf_counter() - t_start
    summary = {"engine": engine, "workers": pool.size if pool is not None else 0,
               "out_dir": cfg.out_dir, "started": started, "wall_s": wall,
               "interrupted": interrupted}
    pj, _ = write_report(cfg.out_dir, ordered, summary)
    failed = sum(r["status"] == "failed" for r in ordered)
    if not cfg.quiet:
        n = {s: sum(r["status"] == s for r in ordered) for s in ("done", "skipped", "failed")}
        print(f"jaxwarp: batch: {n['done']} done, {n['skipped']} skipped, {n['failed']} failed"
              f"{', interrupted' if interrupted else ''} in {wall:.1f} s ({engine}); report {pj}",
              file=sys.stderr)
        for r in ordered:
            if r["status"] == "failed":
                print(f"jaxwarp: failed: {r['input']}: {r['error']}", file=sys.stderr)
    if interrupted:
        return 130
    return 1 if failed else 0


def _drive(pool, plans: list[_Plan], manifest: Manifest, rows: dict, bars: _Bars) -> None:
    """Feed the pool until every plan is finished."""
    queue = deque((p, t) for p in plans for t in p.tasks)
    idle: set[int] = set()
    running: dict[int, tuple[_Plan, Task]] = {}
    left = {id(p): len(p.tasks) for p in plans}
    failed_plans: set[int] = set()

    def finish(plan: _Plan, res: VideoResult) -> None:
        res.reason = plan.reason
        d = res.as_dict()
        manifest.record(plan.job, plan.sha256, plan.settings, plan.digest, d)
        rows[plan.job.key] = {**d, **_row(plan.job, res.status, reason=plan.reason)}
        bars.video_done()

    def segment_done(plan: _Plan, res: VideoResult) -> None:
        left[id(plan)] -= 1
        if res.status != "done" and id(plan) not in failed_plans:
            failed_plans.add(id(plan))
            err = res.error if res.segment is None else f"segment {res.segment}: {res.error}"
            res.error = err
            res.output = plan.job.output
            finish(plan, res)
        if res.status == "done":
            plan.results[res.segment if res.segment is not None else 0] = res
        if left[id(plan)] == 0 and id(plan) not in failed_plans:
            if len(plan.tasks) == 1 and plan.tasks[0].segment is None:
                finish(plan, res)
            else:
                try:
                    finish(plan, _join(plan))
                except Exception as exc:  # noqa: BLE001 - one video's failure
                    finish(plan, VideoResult(plan.job.key, plan.job.input, plan.job.output,
                                             status="failed", error=f"joining the segments: "
                                             f"{' '.join(str(exc).split())}"))
        if left[id(plan)] == 0 and id(plan) in failed_plans:
            _sweep(r.output for r in plan.results.values())
            _sweep(r.meshes for r in plan.results.values() if r.meshes)

    waiting = time.monotonic()  # since when no worker has been ready
    while queue or running:
        if idle or running:
            waiting = time.monotonic()
        elif time.monotonic() - waiting > START_TIMEOUT_S:
            raise BatchError(f"no worker started within {START_TIMEOUT_S:g} s (on Ray: does "
                             f"the cluster have the CPUs or GPUs the workers ask for?)")
        for e in pool.events(0.2):
            if e.kind == "broken":
                raise BatchError(f"a worker could not start: {e.message}")
            if e.kind == "ready":
                idle.add(e.slot)
            elif e.kind == "progress":
                bars.frames(e.slot, e.done, e.total)
            elif e.kind in ("done", "died"):
                plan, task = running.pop(e.slot)
                if e.kind == "done":
                    idle.add(e.slot)
                    res = e.result
                else:  # the pool starts a new worker; it reports ready
                    res = VideoResult(task.key, task.input, task.output, status="failed",
                                      error=f"{e.message} while correcting it",
                                      engine=pool.engine, segment=task.segment)
                    _sweep(partial_files(task.output))
                segment_done(plan, res)
        while idle and queue:
            plan, task = queue.popleft()
            if id(plan) in failed_plans:  # another segment failed: skip the rest
                left[id(plan)] -= 1
                continue
            slot = min(idle)
            idle.discard(slot)
            if plan.started is None:
                plan.started = time.perf_counter()
            running[slot] = (plan, task)
            bars.start(slot, task)
            pool.submit(slot, task)
