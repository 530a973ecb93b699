"""Partial files carry their writer's pid and host; a run killed outright (SIGKILL, or SIGTERM
left to its default) leaves one, and the next writer of the same output removes it. Partials of
live processes and of other hosts are left alone."""

import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from jaxwarp import video as V

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
posix = pytest.mark.skipif(os.name != "posix", reason="process ids are checked with kill(pid, 0)")

# The writer process loads jaxwarp.video alone (not the solver behind jaxwarp's __init__): fast.
WRITER = """
import os, sys, time, types
import numpy as np
pkg = types.ModuleType("jaxwarp")
pkg.__path__ = [os.path.join(os.getcwd(), "jaxwarp")]
sys.modules["jaxwarp"] = pkg
from jaxwarp import video as V
w = V.VideoWriter(sys.argv[1], 32, 32, 10, preset="ultrafast")
w.write(np.zeros((32, 32, 3), np.uint8))
print("ready", flush=True)
time.sleep(120)
"""


def _partials(d):
    return sorted(n for n in os.listdir(d) if ".partial-" in n)


@pytest.fixture(scope="module")
def writers(tmp_path_factory):
    """Three processes, each holding a writer open on its own output."""
    if os.name != "posix":
        pytest.skip("process ids are checked with kill(pid, 0)")
    procs = {}
    for name in ("kill", "term", "live"):
        out = str(tmp_path_factory.mktemp(name) / "out.mp4")
        procs[name] = (subprocess.Popen([sys.executable, "-c", WRITER, out], cwd=ROOT,
                                        stdout=subprocess.PIPE, text=True), out)
    try:
        for p, _ in procs.values():
            assert p.stdout.readline().strip() == "ready"
        yield procs
    finally:
        for p, _ in procs.values():
            p.kill()
            p.wait()


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _name_with_pid(out, pid, host=None):
    tmp = V.partial_path(out)
    os.remove(tmp)
    name = os.path.basename(tmp)
    m = re.match(r"(\..*\.partial-)(\d+)-(\w+)(-[0-9a-f]{8}\.\w+)$", name)
    assert m and int(m.group(2)) == os.getpid()
    return os.path.join(os.path.dirname(tmp), m.group(1) + f"{pid}-{host or m.group(3)}"
                        + m.group(4))


def test_partial_name_holds_pid_and_keeps_the_extension(tmp_path):
    tmp = V.partial_path(str(tmp_path / "clip.v1.mp4"))
    name = os.path.basename(tmp)
    assert name.startswith(".clip.v1.partial-") and name.endswith(".mp4")
    assert f"-{os.getpid()}-" in name


@pytest.mark.parametrize("which, sig", [("kill", "SIGKILL"), ("term", "SIGTERM")])
def test_killed_run_leaves_a_partial_that_the_next_run_removes(writers, which, sig):
    p, out = writers[which]
    d = os.path.dirname(out)
    p.send_signal(getattr(signal, sig))
    p.wait(timeout=60)
    left = _partials(d)
    assert len(left) == 1 and V.stale_partials(out) == [os.path.join(d, left[0])]
    with V.VideoWriter(out, 32, 32, 10, preset="ultrafast") as w:
        assert len(_partials(d)) == 1 and left[0] not in _partials(d)
        w.write(np.zeros((32, 32, 3), np.uint8))
    assert os.listdir(d) == ["out.mp4"]


def test_partial_of_a_live_writer_is_kept(writers):
    p, out = writers["live"]
    d = os.path.dirname(out)
    theirs = _partials(d)
    assert len(theirs) == 1 and p.poll() is None and V.stale_partials(out) == []
    V.write_frames_as_video(out, np.zeros((1, 32, 32, 3), np.uint8), preset="ultrafast")
    assert _partials(d) == theirs and os.path.exists(out)


@posix
def test_only_this_hosts_dead_partials_of_the_same_output_are_removed(tmp_path):
    out = str(tmp_path / "a.png")
    dead = _dead_pid()
    stale = _name_with_pid(out, dead)
    other_host = _name_with_pid(out, dead, host="otherhost")
    other_output = _name_with_pid(str(tmp_path / "b.png"), dead)
    other_ext = stale[:-4] + ".jpg"
    older_style = str(tmp_path / ".a.partial-k2j4x9_q.png")  # made by mkstemp, no pid
    for p in (stale, other_host, other_output, other_ext, older_style):
        open(p, "wb").close()
    assert V.stale_partials(out) == [stale]
    V.write_image(out, np.zeros((4, 4, 3), np.uint8))
    assert not os.path.exists(stale)
    assert all(os.path.exists(p) for p in (other_host, other_output, other_ext, older_style))
