"""A stream that ends before the frame count its container declares is an error unless the
caller allows it: a cut mp4 whose index (moov) is at the front still declares every frame."""

import os
import warnings

import av
import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip

N = 48


def _faststart(src, dst):
    """Remux `src` with its index at the front, as phones and web encoders write it."""
    with av.open(src) as i, av.open(dst, "w", options={"movflags": "faststart"}) as o:
        streams = {s.index: o.add_stream_from_template(s) for s in i.streams}
        for p in i.demux():
            if p.size:
                p.stream = streams[p.stream.index]
                o.mux(p)
    return dst


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    d = tmp_path_factory.mktemp("trunc")
    whole = _faststart(tone_clip(str(d / "src.mp4"), N), str(d / "whole.mp4"))
    data = open(whole, "rb").read()
    cut = str(d / "cut.mp4")
    with open(cut, "wb") as f:
        f.write(data[: len(data) // 2])
    return whole, cut


def test_the_cut_file_still_declares_every_frame(clips):
    info = V.probe(clips[1])
    assert info.frame_count == N and info.frame_count_exact
    assert V.count_frames(clips[1]) < N  # the packets that are really there


def test_whole_file_reads_without_a_word(clips):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(V.read_video(clips[0])) == N


@pytest.mark.parametrize("exact_count", [False, True])
def test_truncated_stream_raises_naming_file_and_counts(clips, exact_count):
    cut = clips[1]
    r = V.VideoReader(cut, info=V.probe(cut, exact_count=exact_count))
    got = []
    with pytest.raises(V.TruncatedVideoError) as e:
        for f in r:
            got.append(f)
    err = e.value
    assert isinstance(err, V.VideoError)
    assert err.path == cut and err.declared == N and err.decoded == len(got)
    assert 0 < len(got) < N
    msg = str(err)
    assert cut in msg and f"{len(got)} of the {N}" in msg and "\n" not in msg


def test_allowed_truncation_warns_and_keeps_the_frames(clips):
    cut = clips[1]
    with pytest.warns(V.VideoWarning, match=f"decoded \\d+ of the {N} frames") as rec:
        frames = V.read_video(cut, allow_truncated=True)
    assert 0 < len(frames) < N
    assert len([w for w in rec if issubclass(w.category, V.VideoWarning)]) == 1
    assert str(len(frames)) in str(rec[0].message)


def test_cli_fails_on_a_truncated_input_and_writes_nothing(clips, tmp_path, capsys):
    from jaxwarp.cli import main

    out = str(tmp_path / "out.mp4")
    rc = main(["correct", clips[1], out, "--fov", "100", "--method", "pannini", "-q",
               "--x264-preset", "ultrafast"])
    assert rc != 0 and os.listdir(tmp_path) == []
    err = capsys.readouterr().err
    assert "ends early" in err and f"of the {N} frames" in err
