"""Output is written to a temporary file and renamed at the end; failures leave nothing."""

import os

import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip


def _files(d):
    return sorted(os.listdir(d))


def test_partial_file_does_not_look_like_the_output(tmp_path):
    out = str(tmp_path / "result.mp4")
    w = V.VideoWriter(out, 32, 32, 10)
    w.write(np.zeros((32, 32, 3), np.uint8))
    names = _files(tmp_path)
    assert "result.mp4" not in names
    assert len(names) == 1 and names[0].startswith(".result.partial")
    w.close()
    assert _files(tmp_path) == ["result.mp4"]


def test_exception_inside_with_removes_partial_and_keeps_old_output(tmp_path):
    out = tmp_path / "result.mp4"
    out.write_bytes(b"previous result")
    with pytest.raises(RuntimeError):
        with V.VideoWriter(str(out), 32, 32, 10) as w:
            w.write(np.zeros((32, 32, 3), np.uint8))
            raise RuntimeError("boom")
    assert _files(tmp_path) == ["result.mp4"]
    assert out.read_bytes() == b"previous result"


def test_closing_with_no_frames_fails_and_leaves_nothing(tmp_path):
    w = V.VideoWriter(str(tmp_path / "empty.mp4"), 32, 32, 10)
    with pytest.raises(V.VideoError):
        w.close()
    assert _files(tmp_path) == []


def test_dropped_writer_leaves_nothing(tmp_path):
    w = V.VideoWriter(str(tmp_path / "x.mp4"), 32, 32, 10)
    w.write(np.zeros((32, 32, 3), np.uint8))
    del w
    import gc

    gc.collect()
    assert _files(tmp_path) == []


def test_writer_refuses_its_own_input(tmp_path):
    src = tone_clip(str(tmp_path / "in.mp4"), 3)
    with pytest.raises(V.VideoError, match="is the input"):
        V.VideoWriter(src, 64, 48, source=V.probe(src))
    assert V.probe(src).frame_count == 3


def test_wrong_frame_size_is_rejected(tmp_path):
    with V.VideoWriter(str(tmp_path / "a.mp4"), 32, 32, 10) as w:
        with pytest.raises(ValueError):
            w.write(np.zeros((16, 32, 3), np.uint8))
        w.write(np.zeros((32, 32, 3), np.uint8))
    assert V.probe(str(tmp_path / "a.mp4")).frame_count == 1
