"""Worker pools: the one interface the scheduler drives, and the local engine behind it.

A pool has `size` slots, each a long-lived `Worker`. The scheduler gives a slot a task with
`submit(slot, task)` and reads `events(timeout)`: a slot became ready (its worker started), made
progress, finished a task, or died (the pool starts a new worker in that slot). `interrupt()`
stops the workers at once (each removes its partial output on the way out); `close()` lets them
finish and exit. `LocalPool` runs one worker process per slot on this machine; `RayPool`
(`jaxwarp.batch._ray`) one Ray actor per slot.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import queue
import signal
import time
from dataclasses import dataclass
from typing import Protocol

from ._worker import Task, VideoResult, Worker

__all__ = ["Event", "Pool", "LocalPool", "core_sets", "Throttle"]


@dataclass
class Event:
    """What a pool reports: kind is ready, progress, done, died or broken (a worker could not
    start: the message says why)."""

    kind: str
    slot: int
    result: VideoResult | None = None
    task: Task | None = None
    done: int = 0
    total: int = 0
    message: str = ""


class Pool(Protocol):
    engine: str
    size: int

    def submit(self, slot: int, task: Task) -> None: ...

    def events(self, timeout: float) -> list[Event]: ...

    def busy(self) -> dict[int, Task]: ...

    @property
    def ready(self) -> set[int]: ...

    def interrupt(self) -> None: ...

    def close(self) -> None: ...


class Throttle:
    """Calls `fn(done, total)` at most every `every` seconds, and always for the last frame."""

    def __init__(self, fn, every: float = 0.25):
        self.fn, self.every, self.last = fn, every, 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if now - self.last >= self.every or done >= total:
            self.last = now
            self.fn(done, total)


def core_sets(n: int) -> list[list[int] | None]:
    """Disjoint CPU sets for n workers on the cores this process may use (None each when there
    are fewer cores than workers)."""
    try:
        cores = sorted(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return [None] * n
    if n > len(cores) or n <= 0:
        return [None] * n
    k, extra = divmod(len(cores), n)
    out, i = [], 0
    for s in range(n):
        m = k + (1 if s < extra else 0)
        out.append(cores[i:i + m])
        i += m
    return out


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _thread_env(threads: int):
    """While a worker is spawned: the OpenMP / BLAS thread counts set to its share of the cores
    (as Ray does for its actors), unless the user set them. BLAS threads that spin while they
    wait cost the other workers their cores."""
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    for k in _THREAD_VARS:
        if saved[k] is None:
            os.environ[k] = str(threads)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)


def _worker_signals():
    """SIGINT and SIGTERM in a worker process: stop at the next frame (`jaxwarp.cli._signals`),
    quietly (the batch says it once); a second signal stops at once."""
    from ..cli._signals import DeferredSignals, Interrupted

    class Quiet(DeferredSignals):
        def _handle(self, signum, frame) -> None:
            if self.signum is not None:
                raise Interrupted(signum)
            self.signum = signum

    return Quiet(restore=False)


def _local_main(slot: int, cores, share: int, tasks, events) -> None:
    """A local worker process: pin to its cores, start a `Worker`, run tasks until None. An
    interrupted task removes its partial output; the process then ends at once."""
    try:
        with _worker_signals():
            if cores:
                os.sched_setaffinity(0, cores)  # before JAX and onnxruntime size their pools
            try:
                w = Worker(f"local/{slot}", "local", len(cores) if cores else share)
            except Exception as exc:  # models missing, JAX broken: the batch cannot run
                events.put(Event("broken", slot, message=f"{type(exc).__name__}: {exc}"))
                return
            events.put(Event("ready", slot, message=w.name))
            while True:
                task = tasks.get()
                if task is None:
                    return
                prog = Throttle(lambda d, t: events.put(Event("progress", slot, done=d,
                                                              total=t)))
                events.put(Event("done", slot, result=w.run(task, prog)))
    except KeyboardInterrupt:
        os._exit(130)  # no interpreter shutdown under native threads cut short


class LocalPool:
    """One worker process per slot (spawned, so JAX starts clean). With `pin`, each is pinned to
    its share of the cores (when there are at least as many cores as workers), which also sizes
    its JAX and onnxruntime thread pools to them.

    Spawned processes re-import the main module: a script that makes a pool (or calls
    `run_batch`) must do it under `if __name__ == "__main__":`.
    """

    engine = "local"

    def __init__(self, workers: int, *, pin: bool = False):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.size = int(workers)
        self._ctx = mp.get_context("spawn")
        self._events = self._ctx.Queue()
        self._cores = core_sets(self.size) if pin else [None] * self.size
        self._threads = max(1, len(os.sched_getaffinity(0)) // self.size)
        self._procs: list = [None] * self.size
        self._tasks: list = [None] * self.size
        self._busy: dict[int, Task] = {}
        self._up: set[int] = set()  # slots whose worker has said it is ready
        self._closing = False
        for s in range(self.size):
            self._start(s)

    def _start(self, slot: int) -> None:
        q = self._ctx.Queue()
        p = self._ctx.Process(target=_local_main, name=f"jaxwarp-batch-{slot}",
                              args=(slot, self._cores[slot], self._threads, q, self._events),
                              daemon=True)
        with _thread_env(self._threads):
            p.start()
        self._procs[slot], self._tasks[slot] = p, q

    def submit(self, slot: int, task: Task) -> None:
        self._busy[slot] = task
        self._tasks[slot].put(task)

    def _drain(self, timeout: float) -> list[Event]:
        out = []
        try:
            out.append(self._events.get(timeout=timeout) if timeout > 0
                       else self._events.get_nowait())
            while True:
                out.append(self._events.get_nowait())
        except queue.Empty:
            pass
        return out

    def events(self, timeout: float) -> list[Event]:
        out = self._drain(timeout)
        dead = [s for s, p in enumerate(self._procs) if p is not None and not p.is_alive()]
        if dead and not self._closing:
            out += self._drain(0.0)  # what a worker sent just before it exited
        for e in out:
            if e.kind == "done":
                self._busy.pop(e.slot, None)
            elif e.kind == "ready":
                self._up.add(e.slot)
        for s in dead:
            if self._closing:
                continue
            task = self._busy.pop(s, None)
            code = self._procs[s].exitcode
            why = (f"killed by signal {-code}" if code is not None and code < 0
                   else f"exited with status {code}")
            out.append(Event("died", s, task=task, message=f"the worker process {why}"))
            self._up.discard(s)
            self._start(s)
        return out

    def busy(self) -> dict[int, Task]:
        return dict(self._busy)

    @property
    def ready(self) -> set[int]:
        """The slots whose worker is up and has no task (a pool that outlives a batch)."""
        return self._up - set(self._busy)

    def interrupt(self) -> None:
        """Stop every worker now: SIGTERM (each aborts its writer), then SIGKILL after 10 s."""
        self._closing = True
        for p in self._procs:
            if p is not None and p.is_alive():
                try:
                    os.kill(p.pid, signal.SIGTERM)
                except OSError:
                    pass
        self._join(10.0)

    def close(self) -> None:
        self._closing = True
        for p, q in zip(self._procs, self._tasks):
            if p is not None and p.is_alive():
                try:
                    q.put(None)
                except (OSError, ValueError):
                    pass
        self._join(10.0)

    def _join(self, grace: float) -> None:
        end = time.monotonic() + grace
        for p in self._procs:
            if p is not None:
                p.join(max(0.0, end - time.monotonic()))
        for p in self._procs:
            if p is not None and p.is_alive():
                p.kill()
                p.join(2.0)
        for q in (*self._tasks, self._events):
            if q is not None:
                q.cancel_join_thread()
                q.close()
