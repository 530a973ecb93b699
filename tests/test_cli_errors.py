"""Errors are one clear line on stderr, a non-zero exit, and no output file."""

import os

import av
import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.cli import main
from jaxwarp.testing import tone_clip


@pytest.fixture
def clip(tmp_path):
    return tone_clip(str(tmp_path / "in.mp4"), 4)


def _run(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    return code, err


def _one_line_error(err, *words):
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("jaxwarp: error:")
    for w in words:
        assert w in lines[0]


def test_missing_input(tmp_path, capsys):
    code, err = _run(capsys, ["correct", str(tmp_path / "nope.mp4"), str(tmp_path / "o.mp4"),
                              "--fov", "100"])
    assert code == 1
    _one_line_error(err, "nope.mp4", "no such file")
    assert os.listdir(tmp_path) == []


def test_unreadable_input(tmp_path, capsys):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"this is not a video at all" * 20)
    code, err = _run(capsys, ["correct", str(bad), str(tmp_path / "o.mp4"), "--fov", "100"])
    assert code == 1
    _one_line_error(err, "cannot read", "bad.mp4")
    assert os.listdir(tmp_path) == ["bad.mp4"]


def test_no_video_stream(tmp_path, capsys):
    p = str(tmp_path / "sound.m4a")
    with av.open(p, "w") as c:
        s = c.add_stream("aac", rate=16000, layout="mono")
        f = av.AudioFrame.from_ndarray(np.zeros((1, 1024), np.float32), format="flt",
                                       layout="mono")
        f.sample_rate, f.pts = 16000, 0
        c.mux(s.encode(f))
        c.mux(s.encode(None))
    code, err = _run(capsys, ["correct", p, str(tmp_path / "o.mp4"), "--fov", "100"])
    assert code == 1
    _one_line_error(err, "no video stream")
    assert not os.path.exists(tmp_path / "o.mp4")


def test_no_focal_and_no_exif(clip, tmp_path, capsys):
    code, err = _run(capsys, ["correct", clip, str(tmp_path / "o.mp4"), "--method", "pannini"])
    assert code == 1
    _one_line_error(err, "no focal length", "--fov")
    assert not os.path.exists(tmp_path / "o.mp4")


def test_photo_without_exif_focal(tmp_path, capsys):
    from PIL import Image

    p = str(tmp_path / "p.jpg")
    Image.fromarray(np.zeros((20, 30, 3), np.uint8)).save(p)
    code, err = _run(capsys, ["correct", p, str(tmp_path / "o.jpg"), "--method", "mercator"])
    assert code == 1
    _one_line_error(err, "no EXIF focal")


def test_output_equal_to_input(clip, capsys):
    before = open(clip, "rb").read()
    code, err = _run(capsys, ["correct", clip, clip, "--fov", "100"])
    assert code == 1
    _one_line_error(err, "is the input")
    same = os.path.join(os.path.dirname(clip), ".", os.path.basename(clip))
    code, err = _run(capsys, ["correct", clip, same, "--fov", "100"])
    assert code == 1
    assert open(clip, "rb").read() == before


@pytest.mark.parametrize("argv, words", [
    (["--fov", "100", "--strength", "1.5"], ["--strength"]),
    (["--fov", "100", "--focal-px", "300"], ["one way only"]),
    (["--fov", "200"], ["FOV"]),
    (["--focal-px", "-3"], ["positive"]),
    (["--fov", "100", "--stride", "2"], ["--stride", "--mode full"]),
    (["--fov", "100", "--mode", "sequential", "--lookahead", "1", "--stride", "3"], ["--stride"]),
    (["--fov", "100", "--backfill", "-2"], ["--backfill", ">= 0"]),
])
def test_bad_options(clip, tmp_path, capsys, argv, words):
    code, err = _run(capsys, ["correct", clip, str(tmp_path / "o.mp4"), "--method", "mercator"]
                     + argv)
    assert code == 1
    _one_line_error(err, *words)
    assert not os.path.exists(tmp_path / "o.mp4")


def test_video_to_image_output_is_refused(clip, tmp_path, capsys):
    code, err = _run(capsys, ["correct", clip, str(tmp_path / "o.png"), "--fov", "100"])
    assert code == 1
    _one_line_error(err, "video file")


def test_missing_output_folder(clip, tmp_path, capsys):
    code, err = _run(capsys, ["correct", clip, str(tmp_path / "no" / "o.mp4"), "--fov", "100"])
    assert code == 1
    _one_line_error(err, "does not exist")


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["correct", "--method", "nonsense", "a.mp4", "b.mp4"])
    assert e.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_unwritable_output_folder(clip, capsys):
    code, err = _run(capsys, ["correct", clip, "/proc/x.mp4", "--fov", "100", "--method",
                              "mercator"])
    assert code == 1
    _one_line_error(err, "cannot write /proc/x.mp4", "not writable")


@pytest.mark.parametrize("name", ["height", "width"])
def test_the_frame_size_is_not_a_setting(clip, tmp_path, capsys, name):
    code, err = _run(capsys, ["correct", clip, str(tmp_path / "o.mp4"), "--fov", "100", "-q",
                              "--set", f"{name}=100"])
    assert code == 1
    _one_line_error(err, f"{name} cannot be overridden")
    assert not os.path.exists(tmp_path / "o.mp4")


def test_a_truncated_video_fails_unless_allowed(tmp_path, capsys):
    # a cut mp4 whose index is at the front declares 48 frames and decodes fewer: an error
    # with no output; with --allow-truncated the decoded frames, and one warning line
    whole = str(tmp_path / "whole.mp4")
    with av.open(tone_clip(str(tmp_path / "src.mp4"), 48)) as i, \
            av.open(whole, "w", options={"movflags": "faststart"}) as o:
        streams = {s.index: o.add_stream_from_template(s) for s in i.streams}
        for p in i.demux():
            if p.size:
                p.stream = streams[p.stream.index]
                o.mux(p)
    data = open(whole, "rb").read()
    cut = str(tmp_path / "cut.mp4")
    open(cut, "wb").write(data[: len(data) // 2])
    out = tmp_path / "o.mp4"
    argv = ["correct", cut, str(out), "--fov", "100", "--method", "mercator", "-q",
            "--x264-preset", "ultrafast"]
    capsys.readouterr()
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cut.mp4" in err[0] and "48" in err[0], err
    assert not out.exists() and not [p for p in os.listdir(tmp_path) if "partial" in p]
    assert main(argv + ["--allow-truncated"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jaxwarp: warning: "), err
    n = len(V.read_video(str(out)))
    assert 0 < n < 48

