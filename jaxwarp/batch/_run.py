"""The batch scheduler: the one code path both engines run.

jobs -> (manifest: skip what is done) -> plans -> tasks on a pool's slots -> results ->
manifest, report, progress. A whole video is one task. A video split across workers is three
stages of tasks (perceive its segments, solve it, render its segments; see `_split`) and a
join. Ctrl-C (or SIGTERM) stops the workers, removes the partial files of what was in flight
and keeps everything finished.
"""

from __future__ import annotations

import datetime
import os
import shutil
import sys
import time
from collections import deque
from dataclasses import dataclass, field

from ._jobs import BatchError, Job, job_settings, settings_hash
from ._manifest import Manifest
from ._report import write_report
from ._worker import Task, VideoResult

__all__ = ["BatchConfig", "run_batch", "check_out_dir", "make_pool", "WORK_DIR"]

WORK_DIR = ".jaxwarp-batch"  # inside DIR: a split video's records, meshes and pieces
START_TIMEOUT_S = 300.0  # the longest wait for the first worker to be ready


@dataclass
class BatchConfig:
    """How a batch runs.

    Attributes:
        out_dir: DIR.
        engine: "local" or "ray". workers: slots (None: one per core, or per GPU on Ray).
        ray_address: None for a local Ray instance, else the cluster's address.
        redo: run every job, whatever the manifest says.
        split: segment length in frames for long videos (0: never split); warmup: the frames
            each segment perceives before its first (None: the perception's window, the
            least that gives every segment one worker's lines; a shorter one is raised to it
            with a warning: `_split.split_warmup`).
        save_meshes: write each output's meshes to OUTPUT.meshes.npy.
        quiet: no progress bars or summary line.
        pin: give each local worker (and each actor of a local Ray instance) its own cores.
    """

    out_dir: str
    engine: str = "local"
    workers: int | None = None
    ray_address: str | None = None
    redo: bool = False
    split: int = 0
    warmup: int | None = None
    save_meshes: bool = False
    quiet: bool = False
    pin: bool = False


def check_out_dir(path: str) -> str:
    """Create DIR and prove it writable, or raise `BatchError` (before any work starts)."""
    from .. import video as V

    path = os.path.abspath(path)
    try:
        os.makedirs(path, exist_ok=True)
        os.remove(V.partial_path(os.path.join(path, "write-test")))
    except (OSError, V.VideoError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise BatchError(f"cannot write to the output folder {path}: {why}") from None
    return path


def make_pool(cfg: BatchConfig):
    """The engine's pool of workers."""
    if cfg.engine == "ray":
        from ._ray import RayPool

        return RayPool(cfg.ray_address, cfg.workers, pin=cfg.pin)
    from ._pool import LocalPool

    return LocalPool(cfg.workers or len(os.sched_getaffinity(0)), pin=cfg.pin)


def _meshes_path(output: str) -> str:
    return output + ".meshes.npy"


def _outputs_of(task: Task) -> list[str]:
    """The files a task writes (for their partials)."""
    out = [task.output]
    if task.kind == "video":
        base, ext = os.path.splitext(task.output)
        out.append(base + "_side_by_side" + ext)
        if task.meshes:
            out.append(task.meshes)
    return out


def _sweep(task: Task) -> None:
    """Remove what a stopped or dead worker left of `task` (its process is gone)."""
    from .. import video as V

    for p in _outputs_of(task):
        V.remove_stale_partials(p)


@dataclass
class _Plan:
    """One job's way through the batch: its stages of tasks, in order."""

    job: Job
    sha256: str | None
    settings: dict
    digest: str
    reason: str
    options: dict
    stages: list  # of lists of Tasks; a split video's later stages are made when they are due
    work: str | None = None  # a split video's work folder prefix
    segments: list = field(default_factory=list)
    results: dict = field(default_factory=dict)  # task kind -> the results of its stage
    started: float | None = None
    failed: bool = False


def _row(job: Job, status: str, **kw) -> dict:
    return {"input": job.input, "output": job.output or None, "status": status, **kw}


def _split_note(opts: dict) -> str | None:
    """Why these settings cannot be split (None: they can)."""
    if opts.get("method", "ours") != "ours" or opts.get("mode", "full") != "full":
        return "not split: --split shares the joint solve of --mode full with --method ours"
    return None


def _plan_job(job: Job, options: dict, cfg: BatchConfig, d, settings, digest) -> _Plan:
    opts = {**options, **job.overrides}
    if any(k in job.overrides for k in ("fov", "focal_px", "focal_35mm")):
        for k in ("fov", "focal_px", "focal_35mm"):
            opts[k] = job.overrides.get(k)
    meshes = _meshes_path(job.output) if cfg.save_meshes else None
    whole = Task("video", job.key, job.input, job.output, opts, meshes)
    plan = _Plan(job, d.sha256, settings, digest, d.reason, opts, [[whole]])
    if cfg.split <= 0 or _split_note(opts):
        return plan
    from .. import video as V
    from ._split import backfill_lead, detection_period, plan_segments

    try:
        n = V.probe(job.input).frame_count
    except V.VideoError:
        return plan  # the worker reports it
    segs = plan_segments(n, cfg.split, cfg.warmup, detection_period(),
                         backfill_lead(opts.get("backfill")))
    if len(segs) == 1:
        return plan
    work = os.path.join(cfg.out_dir, WORK_DIR)
    os.makedirs(work, exist_ok=True)
    plan.work = os.path.join(work, job.key.replace("/", "__"))
    plan.segments = segs
    plan.stages = [[Task("perceive", job.key, job.input, f"{plan.work}.{s.index:04d}.pkl", opts,
                         frames=s.perceive, keep=s.emit, segment=s.index)
                    for s in segs]]
    return plan


def _next_stage(plan: _Plan) -> list[Task]:
    """A split video's next tasks once a stage is done: perceive -> solve -> render."""
    done = plan.stages[-1][0].kind
    j, opts = plan.job, plan.options
    if done == "perceive":
        parts = tuple(t.output for t in plan.stages[-1])
        return [Task("solve", j.key, j.input, f"{plan.work}.meshes.npy", opts, parts=parts)]
    if done == "solve":
        ext = os.path.splitext(j.output)[1]
        meshes = plan.stages[-1][0].output
        return [Task("render", j.key, j.input, f"{plan.work}.{s.index:04d}{ext}", opts,
                     meshes=meshes, frames=s.emit, segment=s.index) for s in plan.segments]
    return []


def _join(plan: _Plan, cfg: BatchConfig) -> VideoResult:
    """A split video's result: its rendered pieces joined into the output, and the numbers of
    its stages."""
    import numpy as np

    from ._join import join_pieces
    from ._tally import save_meshes

    j, o = plan.job, plan.options
    rs = [r for stage in plan.results.values() for r in stage]
    solved = plan.results["solve"][0]
    pieces = [t.output for t in plan.stages[-1]]
    n = join_pieces(pieces, j.input, j.output, copy_audio=not o.get("no_audio"),
                    crf=o.get("crf", 18), preset=o.get("x264_preset", "medium"))
    meshes = None
    if cfg.save_meshes:
        meshes = save_meshes(_meshes_path(j.output), np.load(solved.output))
    wall = time.perf_counter() - plan.started
    workers = sorted({r.worker for r in rs if r.worker})
    return VideoResult(
        key=j.key, input=j.input, output=j.output, frames_in=solved.frames_in, frames_out=n,
        video_fps=rs[0].video_fps, fps=n / wall if wall > 0 else None, wall_s=wall,
        faces_seen=solved.faces_seen, face_displacement_px=solved.face_displacement_px,
        segments=len(plan.segments), worker="; ".join(workers), engine=rs[0].engine,
        warnings=sorted({w for r in rs for w in r.warnings}), meshes=meshes)


def _clean(plan: _Plan) -> None:
    """Remove a split video's work files."""
    if plan.work is None:
        return
    folder, prefix = os.path.split(plan.work)
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if name.startswith(os.path.basename(prefix) + "."):
            try:
                os.remove(os.path.join(folder, name))
            except OSError:
                pass


class _Bars:
    """Progress: one bar for the videos, one per worker for its current task's frames."""

    def __init__(self, total: int, slots: int, quiet: bool):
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
            name = task.key if task.segment is None else f"{task.key} {task.kind} #{task.segment}"
            b.reset(total=0)
            b.set_description_str(f"worker {slot}: {name}", refresh=False)

    def frames(self, slot: int, done: int, total: int) -> None:
        if self.slots:
            b = self.slots[slot]
            b.total, b.n = total, done
            b.refresh()

    def video_done(self) -> None:
        if self.videos:
            self.videos.update(1)

    def close(self) -> None:
        for b in (self.slots or []):
            b.close()
        if self.videos:
            self.videos.close()


def run_batch(jobs: list[Job], options: dict, cfg: BatchConfig, *, pool=None) -> int:
    """Run a batch; returns the exit status: 0 (all done or skipped), 1 (any failed), 130 / 143
    (interrupted by SIGINT / SIGTERM). Raises `BatchError` for a problem found before any work
    starts. `pool`: a running pool to use and leave running (else one is started and closed)."""
    from .. import video as V

    t_start = time.perf_counter()
    started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    cfg.out_dir = check_out_dir(cfg.out_dir)
    try:
        manifest = Manifest(cfg.out_dir)
        manifest.compact()  # what a killed batch left in the log
    except (ValueError, OSError) as exc:
        raise BatchError(str(exc)) from None
    if cfg.split > 0:
        from ._split import split_warmup

        cfg.warmup = split_warmup(cfg.warmup)
    extra = {"split": cfg.split, "warmup": cfg.warmup if cfg.split else None}
    rows: dict[str, dict] = {}
    plans: list[_Plan] = []
    for job in jobs:
        if job.error is not None:
            rows[job.key] = _row(job, "failed", error=job.error)
            continue
        V.remove_stale_partials(job.output)  # left by a killed earlier run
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
    own = pool is None
    bars = None
    code = 0
    engine = cfg.engine if own else pool.engine
    try:
        if plans:
            if own:
                pool = make_pool(cfg)
            engine = pool.engine
            bars = _Bars(len(plans), pool.size, cfg.quiet)
            _drive(pool, plans, manifest, rows, bars, cfg)
    except BatchError as exc:  # no worker could start: report what is done, then say so
        for p in plans:
            if p.job.key not in rows:
                rows[p.job.key] = _row(p.job, "failed", reason=p.reason, error=str(exc))
        write_report(cfg.out_dir, [rows[j.key] for j in jobs if j.key in rows],
                     {"engine": engine, "out_dir": cfg.out_dir, "started": started,
                      "error": str(exc)})
        raise
    except KeyboardInterrupt as exc:
        code = getattr(exc, "code", 130)
        if pool is not None:
            busy = pool.busy()
            pool.interrupt()
            for t in busy.values():
                _sweep(t)
        for p in plans:
            if p.job.key not in rows:
                rows[p.job.key] = _row(p.job, "interrupted", reason=p.reason)
    finally:
        if bars is not None:
            bars.close()
        if own and pool is not None and not code:
            pool.close()
        for p in plans:
            _clean(p)
        shutil.rmtree(os.path.join(cfg.out_dir, WORK_DIR), ignore_errors=True)
        manifest.compact()
    ordered = [rows[j.key] for j in jobs if j.key in rows]
    wall = time.perf_counter() - t_start
    summary = {"engine": engine, "workers": pool.size if pool is not None else 0,
               "out_dir": cfg.out_dir, "started": started, "wall_s": wall,
               "interrupted": bool(code)}
    pj, _ = write_report(cfg.out_dir, ordered, summary)
    failed = sum(r["status"] == "failed" for r in ordered)
    if not cfg.quiet:
        n = {s: sum(r["status"] == s for r in ordered) for s in ("done", "skipped", "failed")}
        print(f"jaxwarp: batch: {n['done']} done, {n['skipped']} skipped, {n['failed']} failed"
              f"{', interrupted' if code else ''} in {wall:.1f} s ({engine}); report {pj}",
              file=sys.stderr)
        for r in ordered:
            if r["status"] == "failed":
                print(f"jaxwarp: failed: {r['input']}: {r['error']}", file=sys.stderr)
    if code:
        return code
    return 1 if failed else 0


def _drive(pool, plans: list[_Plan], manifest: Manifest, rows: dict, bars: _Bars,
           cfg: BatchConfig) -> None:
    """Feed the pool until every plan is finished."""
    from ..cli._signals import check

    queue = deque((p, t) for p in plans for t in p.stages[0])
    idle: set[int] = set(getattr(pool, "ready", ()))
    running: dict[int, tuple[_Plan, Task]] = {}
    left = {id(p): len(p.stages[0]) for p in plans}

    def finish(plan: _Plan, res: VideoResult) -> None:
        res.reason = plan.reason
        d = res.as_dict()
        manifest.record(plan.job, plan.sha256, plan.settings, plan.digest, d)
        rows[plan.job.key] = {**d, **_row(plan.job, res.status, reason=plan.reason)}
        bars.video_done()
        _clean(plan)

    def fail(plan: _Plan, task: Task, res: VideoResult) -> None:
        plan.failed = True
        if task.kind != "video":
            res.error = f"{task.kind} of segment {task.segment}: {res.error}" \
                if task.segment is not None else f"{task.kind}: {res.error}"
            res.output, res.segment = plan.job.output, None
        finish(plan, res)

    def task_done(plan: _Plan, task: Task, res: VideoResult) -> None:
        left[id(plan)] -= 1
        if plan.failed:
            return
        if res.status != "done":
            fail(plan, task, res)
            return
        plan.results.setdefault(task.kind, []).append(res)
        if left[id(plan)]:
            return
        nxt = _next_stage(plan)
        if task.kind == "video":
            finish(plan, res)
        elif nxt:  # the next stage goes first: a split video finishes before new ones start
            plan.stages.append(nxt)
            left[id(plan)] = len(nxt)
            queue.extendleft((plan, t) for t in reversed(nxt))
        else:
            try:
                finish(plan, _join(plan, cfg))
            except Exception as exc:  # noqa: BLE001 - one video's failure
                fail(plan, task, VideoResult(plan.job.key, plan.job.input, plan.job.output,
                                             status="failed", error=f"joining the segments: "
                                             f"{' '.join(str(exc).split())}"))

    waiting = time.monotonic()  # since when no worker has been ready
    while queue or running:
        check()  # a safe point for Ctrl-C and SIGTERM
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
                idle.discard(e.slot)
                if e.slot not in running:  # died between tasks: a new one reports ready
                    continue
                plan, task = running.pop(e.slot)
                if e.kind == "done":
                    idle.add(e.slot)
                    res = e.result
                else:  # the pool starts a new worker; it reports ready
                    res = VideoResult(task.key, task.input, task.output, status="failed",
                                      error=f"{e.message} while correcting it",
                                      engine=pool.engine, segment=task.segment)
                    _sweep(task)
                task_done(plan, task, res)
        while idle and queue:
            plan, task = queue.popleft()
            if plan.failed:  # another task of this video failed: skip the rest
                left[id(plan)] -= 1
                continue
            slot = min(idle)
            idle.discard(slot)
            if plan.started is None:
                plan.started = time.perf_counter()
            running[slot] = (plan, task)
            bars.start(slot, task)
            pool.submit(slot, task)
