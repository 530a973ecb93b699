"""Ctrl-C and SIGTERM: the run stops at the next frame, removes its partial output and exits 130
(SIGINT) or 143 (SIGTERM), also when the signal comes in the middle of a JAX solve (that used to
end in a segmentation fault at exit, exit 139, about one time in three)."""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from jaxwarp import baselines
from jaxwarp.cli import main
from jaxwarp.testing import tone_clip

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def clip(tmp_path):
    return tone_clip(str(tmp_path / "in.mp4"), 6)


def _signal_on_frame(monkeypatch, k, action):
    calls = {"n": 0}
    real = baselines.GlobalWarp.__call__

    def warp(self, frame, focal):  # the real warp; `action` happens on frame k
        calls["n"] += 1
        if calls["n"] == k:
            action()
        return real(self, frame, focal)

    monkeypatch.setattr(baselines.GlobalWarp, "__call__", warp)
    return calls


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"),
                                             (signal.SIGTERM, 143, "terminated")])
def test_a_signal_stops_at_the_next_frame_and_leaves_nothing(clip, tmp_path, capsys,
                                                             monkeypatch, sig, code, word):
    calls = _signal_on_frame(monkeypatch, 3, lambda: os.kill(os.getpid(), sig))
    before = signal.getsignal(sig)
    out = str(tmp_path / "o.mp4")
    assert main(["correct", clip, out, "--fov", "100", "--method", "stereographic", "-q",
                 "--side-by-side"]) == code
    err = capsys.readouterr().err
    assert "stopping after the current step" in err and f"{word}; no output written" in err
    assert calls["n"] == 3  # frame 3 was finished, no frame after it was started
    assert sorted(os.listdir(tmp_path)) == ["in.mp4"]  # no output, no partial file
    assert signal.getsignal(sig) is before


def test_an_interrupt_raised_mid_frame_leaves_nothing(clip, tmp_path, capsys, monkeypatch):
    # what a second Ctrl-C does: KeyboardInterrupt at once, wherever the run is
    def stop():
        raise KeyboardInterrupt

    _signal_on_frame(monkeypatch, 3, stop)
    assert main(["correct", clip, str(tmp_path / "o.mp4"), "--fov", "100", "--method",
                 "stereographic", "-q"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["in.mp4"]


def test_ctrl_c_during_the_solve_exits_130_cleanly(tmp_path):
    from jaxwarp.synthetic import make_scene

    sc = make_scene(160, 120, 8, heads=2, fov=105.0, seed=0, head_size=(200, 240), motion=0.3)
    clip = tone_clip(str(tmp_path / "in.mp4"), list(sc.frames), width=160, height=120)
    proc = subprocess.Popen(
        [sys.executable, "-X", "faulthandler", "-m", "jaxwarp", "correct", clip,
         str(tmp_path / "o.mp4"), "--fov", "105", "--set", "rows=7", "--set", "cols=9",
         "--x264-preset", "ultrafast"], cwd=ROOT, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True)
    err = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")))
    reader.start()
    deadline = time.time() + 240
    while "solving" not in "".join(err) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)  # full mode's joint solve (and its compile) has just begun
    rc = proc.wait(timeout=240)
    reader.join()
    text = "".join(err)
    assert rc == 130, text[-3000:]
    assert "Fatal Python error" not in text and "interrupted; no output written" in text
    assert sorted(os.listdir(tmp_path)) == ["in.mp4"]


def test_the_demo_stops_at_the_next_frame_too(tmp_path, capsys, monkeypatch):
    from jaxwarp import render

    calls = {"n": 0}
    real = render.Renderer.render

    def render_then_signal(self, frame, mesh, **kw):  # the real renderer; SIGINT after frame 1
        calls["n"] += 1
        if calls["n"] == 2:
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, frame, mesh, **kw)

    monkeypatch.setattr(render.Renderer, "render", render_then_signal)
    d = tmp_path / "demo"
    assert main(["demo", "--out-dir", str(d), "-q", "--size", "160x120", "--frames", "4",
                 "--set", "rows=13", "--set", "cols=17"]) == 130
    assert calls["n"] == 2 and "interrupted" in capsys.readouterr().err
    assert sorted(os.listdir(d)) == ["input.mp4"]  # the clip it made, and nothing after it
