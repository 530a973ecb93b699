"""Stages in parallel: bounded queues between threads, with errors and stops carried across.

The heavy calls of every stage release the GIL (PyAV's codecs, onnxruntime, OpenCV, XLA), so a
thread per stage keeps two cores busy: decoding frame n + 2 while frame n + 1 is perceived and
frame n solved and rendered, and the encoder writing frame n - 1. Two pieces:

- `ahead(items, fn, depth)`: a thread that runs `fn` over `items` (or just draws them, with
  `fn` None) up to `depth` results ahead of the consumer, who gets them in order. An exception
  in the thread (the items' own included) is raised in the consumer, once, where the item would
  have come. Closing the consumer's iterator (or leaving its loop by an exception and closing
  it) stops the thread and waits for it; the thread closes `items` in turn, so a chain of
  `ahead`s stops from the end to the start.
- `Behind(write, depth)`: the other way round, for the encoder: `put(x)` queues x, a thread
  calls `write(x)` in order; `close()` waits for the queue to empty and raises the thread's
  error if any; `abort()` drops what is queued and waits for the thread, so that the caller can
  remove the partial output with nothing writing to it.

`limit_threads(n)` caps the thread pools of the libraries (OpenCV's and onnxruntime's), so that
the stages do not ask for more cores than there are.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any, Callable, Generic, Iterable, Iterator, TypeVar

__all__ = ["ahead", "Behind", "limit_threads", "StageClock"]

T = TypeVar("T")
U = TypeVar("U")

_POLL_S = 0.1  # how often a blocked queue operation looks whether it should stop
_ITEM, _ERROR, _END = 0, 1, 2


class StageClock:
    """Seconds spent in each stage (`add(name, seconds)`), from any thread."""

    def __init__(self):
        self._lock = threading.Lock()
        self.seconds: dict[str, float] = {}

    def add(self, name: str, seconds: float) -> None:
        with self._lock:
            self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    def snapshot(self) -> dict[str, float]:
        with self._lock:
            return dict(self.seconds)


def _put(q: queue.Queue, item, stop: threading.Event) -> bool:
    """Put `item` unless asked to stop first; whether it was put."""
    while not stop.is_set():
        try:
            q.put(item, timeout=_POLL_S)
            return True
        except queue.Full:
            continue
    return False


def _close(it) -> None:
    close = getattr(it, "close", None)
    if close is not None:
        close()


class ahead(Generic[U]):
    """`fn(x)` for every x of `items` (or x itself, `fn` None), computed in a thread up to `depth`
    results ahead of the consumer, who iterates this object and gets them in order. `clock`
    adds the thread's busy seconds (drawing the items and `fn`) under `stage` (default `name`).

    The thread starts at once. Errors and stops travel as described in the module docstring;
    `close()` (also a `with` block's end) returns once the thread has ended.
    """

    def __init__(self, items: Iterable[T], fn: Callable[[T], U] | None = None, *,
                 depth: int = 4, name: str = "jaxwarp-stage", clock: StageClock | None = None,
                 stage: str | None = None):
        if depth < 1:
            raise ValueError(f"depth must be >= 1, got {depth}")
        self.name = name
        self._items, self._fn = items, fn
        self._q: queue.Queue = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._done = False
        self._clock, self._stage = clock, stage or name
        self._thread = threading.Thread(target=self._work, name=name, daemon=True)
        self._thread.start()

    def _work(self) -> None:
        q, stop, fn, clock = self._q, self._stop, self._fn, self._clock
        it = None
        try:
            it = iter(self._items)
            while not stop.is_set():
                t = time.perf_counter()
                try:
                    x = next(it)
                except StopIteration:
                    break
                y = x if fn is None else fn(x)
                if clock is not None:
                    clock.add(self._stage, time.perf_counter() - t)
                if not _put(q, (_ITEM, y), stop):
                    return
            _put(q, (_END, None), stop)
        except BaseException as exc:  # the consumer raises it: KeyboardInterrupt included
            _put(q, (_ERROR, exc), stop)
        finally:
            try:
                _close(it)  # an upstream stage stops too
            except BaseException as exc:  # pragma: no cover - a stage that fails to stop
                _put(q, (_ERROR, exc), stop)

    def __iter__(self) -> "ahead[U]":
        return self

    def __next__(self) -> U:
        if self._done:
            raise StopIteration
        while True:
            try:
                kind, value = self._q.get(timeout=_POLL_S)
                break
            except queue.Empty:
                if not self._thread.is_alive() and self._q.empty():
                    self.close()
                    raise RuntimeError(f"{self.name} ended without a result") from None
        if kind == _ITEM:
            return value
        self.close()
        if kind == _ERROR:
            raise value
        raise StopIteration

    def close(self) -> None:
        """Stop the thread and wait for it (what it had computed is dropped)."""
        self._done = True
        self._stop.set()
        while self._thread.is_alive():
            try:  # unblock a thread waiting to put
                self._q.get_nowait()
            except queue.Empty:
                pass
            self._thread.join(_POLL_S)

    def __enter__(self) -> "ahead[U]":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        self._stop.set()


class Behind(Generic[T]):
    """`write(x)` for every `put(x)`, in order, in a thread up to `depth` items behind.

    >>> w = Behind(sink.write, depth=4)
    >>> for rec in records:
    ...     w.put(rec)
    >>> w.close()                  # the last write is done (or its error raised here)

    An error in `write` is raised by the next `put` or by `close`, once; the items after it are
    not written. `abort()` drops what is queued and returns once the thread has ended.
    """

    def __init__(self, write: Callable[[T], Any], *, depth: int = 4,
                 name: str = "jaxwarp-encode", clock: StageClock | None = None,
                 stage: str = "encode"):
        if depth < 1:
            raise ValueError(f"depth must be >= 1, got {depth}")
        self._write = write
        self._q: queue.Queue = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._raised = False
        self._clock, self._stage = clock, stage
        self._thread = threading.Thread(target=self._work, name=name, daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            try:
                kind, x = self._q.get(timeout=_POLL_S)
            except queue.Empty:
                if self._stop.is_set():
                    return
                continue
            if kind == _END or self._stop.is_set():
                return
            t = time.perf_counter()
            try:
                self._write(x)
            except BaseException as exc:
                self._error = exc
                return
            if self._clock is not None:
                self._clock.add(self._stage, time.perf_counter() - t)

    def _raise(self) -> None:
        if self._error is not None and not self._raised:
            self._raised = True
            raise self._error

    def put(self, x: T) -> None:
        """Queue x for writing (waits while `depth` items are queued)."""
        while True:
            self._raise()
            if self._error is not None or not self._thread.is_alive():
                raise RuntimeError("the writer has stopped")
            try:
                self._q.put((_ITEM, x), timeout=_POLL_S)
                return
            except queue.Full:
                continue

    def close(self) -> None:
        """Wait until everything queued is written; raise the writer's error, if any."""
        while self._thread.is_alive():
            self._raise()
            try:
                self._q.put((_END, None), timeout=_POLL_S)
                break
            except queue.Full:
                continue
        while self._thread.is_alive():
            self._thread.join(_POLL_S)
        self._raise()

    def abort(self) -> None:
        """Drop the queued items and wait for the thread (a write in progress finishes)."""
        self._stop.set()
        while self._thread.is_alive():
            try:
                self._q.get_nowait()
            except queue.Empty:
                pass
            self._thread.join(_POLL_S)


_LIMIT: list[int] = []


def limit_threads(n: int | None) -> int | None:
    """Cap OpenCV's thread pool and the onnxruntime sessions made from now on at `n` threads
    each (None: leave them as they are); the cap in force. XLA's pool is fixed when JAX starts
    (the `XLA_FLAGS` of the process)."""
    if n is None:
        return _LIMIT[0] if _LIMIT else None
    n = max(1, int(n))
    import cv2

    from .perception import _models

    cv2.setNumThreads(n)
    _models.set_num_threads(n)
    _LIMIT[:] = [n]
    return n
