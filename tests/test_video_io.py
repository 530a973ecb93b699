"""Decoding and encoding: metadata, frame count, timestamps and pixels survive a round trip."""

from fractions import Fraction

import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip


@pytest.fixture
def clip(tmp_path):
    return tone_clip(str(tmp_path / "in.mp4"), 12, width=64, height=48, fps=Fraction(30000, 1001))


def test_probe_reports_stream_metadata(clip):
    info = V.probe(clip)
    assert (info.width, info.height) == (64, 48)
    assert info.fps == Fraction(30000, 1001)
    assert info.frame_count == 12 and info.frame_count_exact
    assert info.codec == "h264"
    assert info.has_audio and info.audio_codec == "aac" and info.audio_rate == 16000
    assert info.duration == pytest.approx(12 * 1001 / 30000, abs=1.5 / 30)
    assert info.rotation == 0


def test_reader_yields_every_frame_in_order(clip):
    with V.VideoReader(clip) as r:
        frames = list(r.frames())
    assert [f.index for f in frames] == list(range(12))
    assert all(f.image.shape == (48, 64, 3) and f.image.dtype == np.uint8 for f in frames)
    times = [f.time for f in frames]
    assert np.allclose(np.diff(times), 1001 / 30000, atol=1e-3)


def test_round_trip_keeps_count_fps_timestamps_and_pixels(clip, tmp_path):
    info = V.probe(clip)
    out = str(tmp_path / "out.mp4")
    with V.VideoReader(clip) as r, V.VideoWriter(out, 64, 48, source=info, crf=0) as w:
        src_pts = []
        src = []
        for f in r.frames():
            src_pts.append(f.pts)
            src.append(f.image)
            w.write(f.image, f.pts)
    assert w.frames_written == 12
    oi = V.probe(out, exact_count=True)
    assert oi.frame_count == 12 and oi.fps == info.fps and (oi.width, oi.height) == (64, 48)
    with V.VideoReader(out) as r:
        back = list(r.frames())
    assert [f.pts for f in back] == src_pts
    # crf 0 is lossless in YUV; the RGB<->YUV 4:2:0 round trip costs a little.
    err = np.mean([np.abs(a.image.astype(int) - b.astype(int)).mean() for a, b in zip(back, src)])
    assert err < 6.0


def test_hevc_input_is_decoded_and_reencoded_as_hevc(tmp_path):
    src = tone_clip(str(tmp_path / "h.mp4"), 6, codec="libx265", preset="ultrafast")
    info = V.probe(src)
    assert info.codec == "hevc"
    out = str(tmp_path / "o.mov")
    with V.VideoReader(src) as r, V.VideoWriter(out, 64, 48, source=info, preset="ultrafast") as w:
        for f in r.frames():
            w.write(f.image, f.pts)
    oi = V.probe(out)
    assert oi.codec == "hevc" and oi.frame_count == 6 and oi.has_audio


def test_writer_without_timestamps_uses_fps(tmp_path):
    out = str(tmp_path / "plain.mkv")
    frames = np.zeros((5, 32, 48, 3), np.uint8)
    V.write_frames_as_video(out, frames, fps=25)
    info = V.probe(out)
    assert info.frame_count == 5 and info.fps == 25 and not info.has_audio
    assert V.read_video(out).shape == (5, 32, 48, 3)


def test_odd_frame_size_is_kept(tmp_path):
    out = str(tmp_path / "odd.mp4")
    V.write_frames_as_video(out, np.full((3, 33, 45, 3), 128, np.uint8), fps=10)
    info = V.probe(out)
    assert (info.width, info.height) == (45, 33)
    assert V.read_video(out).shape == (3, 33, 45, 3)
