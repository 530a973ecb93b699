"""An output that cannot be created fails at once with one line naming it and the reason; the
half-built writer leaves nothing behind and nothing raises later (from `__del__`)."""

import gc
import os
import sys

import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip

linux_only = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")


@pytest.fixture
def unraisable(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(u))
    return seen


def _one_line(exc, path):
    msg = str(exc)
    assert "\n" not in msg and path in msg
    return msg


@linux_only
def test_writer_into_proc_is_one_clear_error(unraisable):
    with pytest.raises(V.VideoError) as e:
        V.VideoWriter("/proc/x.mp4", 32, 32, 10)
    msg = _one_line(e.value, "/proc/x.mp4")
    assert "cannot create a file in /proc" in msg
    gc.collect()
    assert unraisable == []


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
def test_read_only_folder_names_the_reason(tmp_path, unraisable):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        for make in (lambda p: V.VideoWriter(p, 32, 32, 10),
                     lambda p: V.write_image(p.replace(".mp4", ".png"),
                                             np.zeros((4, 4, 3), np.uint8))):
            with pytest.raises(V.VideoError) as e:
                make(str(d / "x.mp4"))
            assert "ermission denied" in _one_line(e.value, str(d / "x."))
        gc.collect()
        assert unraisable == [] and os.listdir(d) == []
    finally:
        d.chmod(0o755)


def test_output_that_is_a_folder_is_refused_before_any_work(tmp_path):
    (tmp_path / "out.mp4").mkdir()
    with pytest.raises(V.VideoError, match="it is a folder"):
        V.VideoWriter(str(tmp_path / "out.mp4"), 32, 32, 10)
    assert os.listdir(tmp_path) == ["out.mp4"]


def test_half_built_writer_is_quiet(unraisable):
    w = V.VideoWriter.__new__(V.VideoWriter)  # as if __init__ failed before its first line
    w.abort()
    del w
    gc.collect()
    assert unraisable == []


@linux_only
def test_cli_unwritable_output_is_one_line(tmp_path, capsys, unraisable):
    from jaxwarp.cli import main

    clip = tone_clip(str(tmp_path / "in.mp4"), 2, width=32, height=24)
    assert main(["correct", clip, "/proc/x.mp4", "--fov", "100", "--method", "pannini",
                 "-q"]) == 1
    gc.collect()
    err = capsys.readouterr().err
    assert err.startswith("jaxwarp: error: cannot write /proc/x.mp4") and err.count("\n") == 1
    assert "Traceback" not in err and unraisable == []
