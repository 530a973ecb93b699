"""The queues between the stages' threads (`jaxwarp._stages`): order kept, each error raised once
on the consumer's side, and every thread ended when the consumer stops."""

import threading
import time

import pytest

from jaxwarp import _stages
from jaxwarp._stages import Behind, StageClock, ahead, limit_threads


def _alive(name):
    return [t for t in threading.enumerate() if t.name == name]


def test_ahead_keeps_the_order_and_runs_in_another_thread():
    seen = []

    def f(x):
        seen.append(threading.current_thread().name)
        return x * x

    clock = StageClock()
    assert list(ahead(range(20), f, depth=3, name="t-square", clock=clock)) == [
        x * x for x in range(20)]
    assert set(seen) == {"t-square"} and clock.seconds["t-square"] >= 0
    assert not _alive("t-square")


def test_ahead_works_at_most_depth_items_ahead():
    made = []

    def items():
        for i in range(100):
            made.append(i)
            yield i

    it = ahead(items(), depth=2, name="t-depth")
    assert next(it) == 0
    time.sleep(0.3)
    assert len(made) <= 1 + 2 + 1  # taken, queued, and the one waiting to be queued
    it.close()
    assert not _alive("t-depth")


def test_an_error_comes_once_after_the_items_before_it():
    def items():
        yield from (1, 2)
        raise KeyError("item 3")

    it = ahead(items(), depth=4, name="t-error")
    got = []
    with pytest.raises(KeyError, match="item 3"):
        for x in it:
            got.append(x)
    assert got == [1, 2] and list(it) == [] and not _alive("t-error")


def test_closing_a_chain_stops_every_thread_and_closes_the_source():
    closed = []

    def source():
        try:
            for i in range(10**6):
                yield i
        finally:
            closed.append(threading.current_thread().name)

    a = ahead(source(), depth=2, name="t-a")
    b = ahead(a, lambda x: x + 1, depth=2, name="t-b")
    assert next(b) == 1
    b.close()
    assert closed == ["t-a"] and not _alive("t-a") and not _alive("t-b")


def test_behind_writes_in_order_and_close_waits_for_the_last():
    out = []
    w = Behind(lambda x: (time.sleep(0.001), out.append(x)), depth=2, name="t-write")
    for i in range(30):
        w.put(i)
    w.close()
    assert out == list(range(30)) and not _alive("t-write")


def test_a_write_error_is_raised_once_and_nothing_after_it_is_written():
    out = []

    def write(x):
        if x == 3:
            raise OSError("disk full")
        out.append(x)

    w = Behind(write, depth=1, name="t-fail")
    with pytest.raises(OSError, match="disk full"):
        for i in range(100):
            w.put(i)
            time.sleep(0.002)
    with pytest.raises(RuntimeError, match="stopped"):
        w.put(100)
    w.close()  # the error was raised already: not again
    assert out == [0, 1, 2] and not _alive("t-fail")


def test_abort_drops_what_is_queued_and_waits_for_the_thread():
    out, release, busy = [], threading.Event(), threading.Event()

    def write(x):
        busy.set()
        release.wait(5)
        out.append(x)

    w = Behind(write, depth=8, name="t-abort")
    for i in range(5):
        w.put(i)
    assert busy.wait(5)  # item 0 is being written (the others queued) when abort comes
    threading.Timer(0.2, release.set).start()
    w.abort()
    assert out == [0] and not _alive("t-abort")  # the write in progress finished, no other


def test_limit_threads_caps_opencv_and_onnxruntime():
    import cv2

    from jaxwarp.perception import _models

    before = cv2.getNumThreads()
    try:
        assert limit_threads(1) == 1 and cv2.getNumThreads() == 1 and _models.num_threads() == 1
    finally:
        cv2.setNumThreads(before)
        _models.set_num_threads(None)
        _stages._LIMIT.clear()
