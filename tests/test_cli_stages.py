"""`jaxwarp correct` with its stages in threads (decode, perception, solve, encode): the same
video as the serial loop, in a streaming mode and in full mode's two passes, and an error in
the encoder's thread is one line with nothing left behind."""

import functools
import os
import threading

import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.cli import _correct, main
from jaxwarp.synthetic import make_scene
from jaxwarp.testing import tone_clip

FAST = ["-q", "--x264-preset", "ultrafast", "--set", "rows=7", "--set", "cols=9"]


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    sc = make_scene(160, 120, 6, heads=2, fov=105.0, seed=0, head_size=(200, 240), motion=0.3)
    d = tmp_path_factory.mktemp("clip")
    return tone_clip(str(d / "in.mp4"), list(sc.frames), width=160, height=120)


@pytest.mark.parametrize("mode", [["--mode", "sequential", "--lookahead", "2"], ["--mode", "full"]])
def test_the_staged_command_writes_what_the_serial_one_does(clip, tmp_path, monkeypatch, mode):
    staged, serial = str(tmp_path / "staged.mp4"), str(tmp_path / "serial.mp4")
    assert main(["correct", clip, staged, "--fov", "105"] + mode + FAST) == 0
    monkeypatch.setattr(_correct, "_run", functools.partial(_correct._run, staged=False))
    assert main(["correct", clip, serial, "--fov", "105"] + mode + FAST) == 0
    a, b = V.read_video(staged), V.read_video(serial)
    assert a.shape == b.shape == (6, 120, 160, 3)
    np.testing.assert_array_equal(a, b)


def test_an_encoder_error_in_its_thread_is_one_line_and_leaves_nothing(clip, tmp_path, capsys,
                                                                       monkeypatch):
    real, where = V.VideoWriter.write, []

    def write(self, frame, pts=None):
        where.append(threading.current_thread().name)
        if len(where) == 3:
            raise OSError(28, "No space left on device")
        return real(self, frame, pts)

    monkeypatch.setattr(V.VideoWriter, "write", write)
    out = tmp_path / "out"
    out.mkdir()
    assert main(["correct", clip, str(out / "o.mp4"), "--fov", "105", "--mode", "sequential",
                 "--lookahead", "1"] + FAST) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "jaxwarp: error: No space left on device"
    assert set(where) == {"jaxwarp-encode"} and len(where) == 3
    assert os.listdir(out) == []
    assert not [t for t in threading.enumerate() if t.name.startswith("jaxwarp-")
                and t.name != "jaxwarp-precompile"]
