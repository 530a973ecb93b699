"""The Ray engine: one Ray actor per slot, each holding a `Worker` (models, compiled solver).

`--ray` starts a local Ray instance on this machine; `--ray ADDRESS` joins a running cluster
(`ray start --head` on one machine, `ray start --address HEAD:6379` on the others). Actors ask
for one GPU each when the cluster has GPUs (Ray's count of the GPUs its nodes' JAX will see;
a share of one when there are more workers than GPUs), else one CPU. Inputs and DIR must be on storage
every node sees at the same path (workers read and write the files themselves).

Ray is an optional dependency: `pip install "jaxwarp[cluster]"`.
"""

from __future__ import annotations

import os
import socket
import threading
import time

from ._jobs import BatchError
from ._pool import Event, Throttle, core_sets
from ._worker import Task, Worker

__all__ = ["RayPool", "check_address", "RAY_CONNECT_TIMEOUT_S"]

RAY_CONNECT_TIMEOUT_S = 20.0  # joining a cluster: the most we wait before saying it is not there


def _ray():
    try:
        import ray
    except ImportError as exc:
        raise BatchError("--ray needs Ray: pip install \"jaxwarp[cluster]\"") from exc
    return ray


def check_address(address: str, timeout: float = 10.0) -> None:
    """Raise `BatchError` naming the address unless something listens at HOST:PORT (or
    ray://HOST:PORT) within `timeout` seconds. `auto` is left to Ray."""
    if address in ("auto",):
        return
    a = address[len("ray://"):] if address.startswith("ray://") else address
    host, _, port = a.rpartition(":")
    if not host or not port.isdigit():
        raise BatchError(f"Ray address {address!r} is not HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        why = "timed out" if isinstance(exc, socket.timeout) else (exc.strerror or str(exc))
        raise BatchError(f"cannot reach the Ray cluster at {address}: {why}; start it with "
                         f"`ray start --head` there, or run without --ray") from None


def _init(ray, kwargs: dict, what: str, timeout: float | None) -> None:
    """ray.init; joining a cluster, in a thread, so that one that accepts the connection but
    never answers is an error after `timeout` s, not a hang. (A local instance starts in the
    main thread: Ray ties its processes' lives to the thread that starts them.)"""
    if timeout is None:
        try:
            ray.init(**kwargs)
        except Exception as exc:  # noqa: BLE001 - reported as one line
            raise BatchError(f"cannot start Ray at {what}: "
                             f"{' '.join(str(exc).split())[:300]}") from None
        return
    box: dict = {}

    def go():
        try:
            ray.init(**kwargs)
        except BaseException as exc:  # noqa: BLE001 - reported below
            box["error"] = exc
        box["done"] = True

    t = threading.Thread(target=go, name="jaxwarp-ray-init", daemon=True)
    t.start()
    t.join(timeout)
    if not box.get("done"):
        raise BatchError(f"Ray at {what} did not answer within {timeout:g} s")
    if "error" in box:
        exc = box["error"]
        raise BatchError(f"cannot start Ray at {what}: {' '.join(str(exc).split())[:300]}")


class _Board:
    """Progress of the running tasks, written by the workers, read by the scheduler."""

    def __init__(self):
        self._p: dict[int, tuple[int, int]] = {}

    def update(self, slot: int, done: int, total: int) -> None:
        self._p[slot] = (done, total)

    def take(self) -> dict:
        p, self._p = self._p, {}
        return p


class _RayWorker:
    """A `Worker` as a Ray actor. A task cancelled by the scheduler stops at the next frame
    (removing its partial output)."""

    def __init__(self, slot: int, board, cores, share: int):
        if cores:
            os.sched_setaffinity(0, cores)
        self.slot, self.board = slot, board
        self.worker = Worker(f"ray/{slot}", "ray", len(cores) if cores else share)

    def name(self) -> str:
        return self.worker.name

    def run(self, task: Task):
        import ray

        ctx = ray.get_runtime_context()
        send = Throttle(lambda d, t: self.board.update.remote(self.slot, d, t))

        def progress(done, total):
            if ctx.is_canceled():
                raise KeyboardInterrupt
            send(done, total)

        return self.worker.run(task, progress)


class RayPool:
    """Slots as Ray actors. `address` None starts a local instance with `workers` CPUs (with
    `pin`, each actor pinned to its cores as the local engine does); else joins that cluster."""

    engine = "ray"

    def __init__(self, address: str | None, workers: int | None, *, pin: bool = False):
        ray = _ray()
        self._ray = ray
        import jaxwarp

        here = os.path.dirname(os.path.dirname(os.path.abspath(jaxwarp.__file__)))
        self._local = address is None
        if self._local:
            ncpu = workers or len(os.sched_getaffinity(0))
            path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p)
            kw = dict(num_cpus=ncpu, include_dashboard=False, log_to_driver=False,
                      configure_logging=False)
            # The instance's processes inherit the environment they start in, so its workers
            # import this jaxwarp. (A runtime_env with the same variable makes every actor wait
            # for Ray's runtime-env agent: about 0.8 s more per start here.)
            before = os.environ.get("PYTHONPATH")
            os.environ["PYTHONPATH"] = path
            try:
                _init(ray, kw, "a local instance", None)
            finally:
                if before is None:
                    os.environ.pop("PYTHONPATH", None)
                else:
                    os.environ["PYTHONPATH"] = before
        else:
            check_address(address)
            _init(ray, dict(address=address, log_to_driver=False, configure_logging=False),
                  address, RAY_CONNECT_TIMEOUT_S)
        res = ray.cluster_resources()
        gpus, cpus = int(res.get("GPU", 0)), max(1, int(res.get("CPU", 1)))
        self.size = int(workers or (gpus or cpus))
        # One GPU per actor; more actors than GPUs share them (fractions Ray can place).
        self._per = ({"num_cpus": 1, "num_gpus": min(1.0, gpus / self.size)} if gpus
                     else {"num_cpus": 1})
        self._cores = core_sets(self.size) if self._local and pin else [None] * self.size
        self._board = ray.remote(_Board).options(num_cpus=0).remote()
        self._cls = ray.remote(_RayWorker)
        self._actors: list = [None] * self.size
        self._starting: dict = {}  # ref of name() -> slot
        self._inflight: dict = {}  # ref of run() -> (slot, task)
        self._up: set[int] = set()  # slots whose actor has said it is ready
        for s in range(self.size):
            self._start(s)

    def _start(self, slot: int) -> None:
        a = self._cls.options(**self._per, max_restarts=0).remote(
            slot, self._board, self._cores[slot], int(self._per["num_cpus"]))
        self._actors[slot] = a
        self._starting[a.name.remote()] = slot

    def submit(self, slot: int, task: Task) -> None:
        self._inflight[self._actors[slot].run.remote(task)] = (slot, task)

    def busy(self) -> dict[int, Task]:
        return {s: t for s, t in self._inflight.values()}

    @property
    def ready(self) -> set[int]:
        """The slots whose actor is up and has no task (a pool that outlives a batch)."""
        return self._up - set(self.busy())

    def events(self, timeout: float) -> list[Event]:
        ray = self._ray
        out: list[Event] = []
        refs = list(self._starting) + list(self._inflight)
        if refs:
            ready, _ = ray.wait(refs, num_returns=1, timeout=timeout)
            if ready:
                ready, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
        else:
            time.sleep(timeout)
            ready = []
        for ref in ready:
            if ref in self._starting:
                slot = self._starting.pop(ref)
                try:
                    out.append(Event("ready", slot, message=ray.get(ref)))
                    self._up.add(slot)
                except ray.exceptions.RayActorError as exc:
                    out.append(Event("broken", slot, message=_why(exc)))
                continue
            slot, task = self._inflight.pop(ref)
            try:
                out.append(Event("done", slot, result=ray.get(ref)))
            except ray.exceptions.RayActorError as exc:
                out.append(Event("died", slot, task=task,
                                 message=f"the worker actor died: {_why(exc)}"))
                self._up.discard(slot)
                self._start(slot)
            except ray.exceptions.RayTaskError as exc:
                out.append(Event("died", slot, task=task, message=_why(exc)))
        try:
            for slot, (d, t) in ray.get(self._board.take.remote(), timeout=5).items():
                out.append(Event("progress", slot, done=d, total=t))
        except Exception:  # noqa: BLE001 - progress is best effort
            pass
        return out

    def interrupt(self) -> None:
        """Cancel the running tasks (each stops at its next frame and removes its partial
        file), wait up to 10 s, then kill the actors."""
        ray = self._ray
        for ref in list(self._inflight):
            try:
                ray.cancel(ref)
            except Exception:  # noqa: BLE001
                pass
        if self._inflight:
            ray.wait(list(self._inflight), num_returns=len(self._inflight), timeout=10)
        self._inflight.clear()
        self.close()

    def close(self) -> None:
        ray = self._ray
        for a in self._actors:
            if a is not None:
                try:
                    ray.kill(a)
                except Exception:  # noqa: BLE001
                    pass
        self._actors = [None] * self.size
        try:
            ray.shutdown()
        except Exception:  # noqa: BLE001
            pass


def _why(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:300] or type(exc).__name__
