"""Ctrl-C and SIGTERM: stop at a safe point, remove the partial output, exit 130 / 143.

Python's default SIGINT handler raises KeyboardInterrupt wherever the main thread happens to be.
During a correction that is, most of the time, inside JAX (tracing, XLA compiling or running a
solve) or onnxruntime. An exception there leaves their native state half-updated while their
worker threads still run, and the interpreter's shutdown then tears that state down under them:
the process died with a segmentation fault (exit 139) about one time in three instead of
exiting 130. So while a command runs, the first SIGINT or SIGTERM only sets a flag, and the
command's loops call `check()` between frames, where nothing native is in flight; `check()`
raises `Interrupted` there and the usual clean-up (removing the partial files) runs. A second
signal raises at once (the user insists); `main` then ends the process without the interpreter's
shutdown, so that this path cannot crash either.
"""

from __future__ import annotations

import signal
import sys
import threading

__all__ = ["Interrupted", "DeferredSignals", "check", "Checkpoints"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_active: list["DeferredSignals"] = []


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; `code` is the exit status: 128 + the signal (130, 143)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.code = 128 + int(signum)


class DeferredSignals:
    """While active (a `with` block in the main thread), SIGINT and SIGTERM set a flag; `check()`
    raises `Interrupted` at the caller's safe points. Elsewhere it is inert.

    `restore=False` leaves the handlers in place after the block, for a process that is about to
    exit: a signal in its last moments is then noted, not raised inside the shutdown.
    """

    def __init__(self, *, restore: bool = True,
                 message: str = "jaxwarp: stopping after the current step (press Ctrl-C again "
                                "to stop at once)"):
        self.signum: int | None = None
        self.message = message
        self.restore = restore
        self._old: dict = {}

    def _handle(self, signum, frame) -> None:
        if self.signum is not None:
            raise Interrupted(signum)
        self.signum = signum
        print(self.message, file=sys.stderr, flush=True)

    def check(self) -> None:
        """Raise `Interrupted` if a signal arrived."""
        if self.signum is not None:
            raise Interrupted(self.signum)

    def __enter__(self) -> "DeferredSignals":
        if threading.current_thread() is threading.main_thread():
            for s in _SIGNALS:
                self._old[s] = signal.signal(s, self._handle)
        _active.append(self)
        return self

    def __exit__(self, *exc) -> None:
        _active.remove(self)
        if self.restore:
            for s, old in self._old.items():
                signal.signal(s, old)
        self._old = {}


def check() -> None:
    """A safe point: raise `Interrupted` if SIGINT or SIGTERM arrived under the active
    `DeferredSignals` (nothing happens without one)."""
    if _active:
        _active[-1].check()


class Checkpoints:
    """A `jaxwarp.Corrector` observer whose every call is a safe point (`check()`): a loop that
    only drives a Corrector (the demo, through `correct_video`) stops at its next frame."""

    def started(self, corrector) -> None:
        check()

    def pushed(self, index, frame, info, mask) -> None:
        check()

    def finishing(self, corrector) -> None:
        check()

    def emitted(self, record) -> None:
        check()

    def finished(self, stats) -> None:
        check()
