"""The audio stream is copied untouched: same codec, same packets, same length."""

import av
import numpy as np

from jaxwarp import video as V
from jaxwarp.testing import tone_clip


def _audio_packets(path):
    with av.open(path) as c:
        a = c.streams.audio[0]
        return [(p.pts, bytes(p)) for p in c.demux(a) if p.size]


def _transcode(src, out, **kw):
    info = V.probe(src)
    with V.VideoReader(src) as r, V.VideoWriter(out, info.width, info.height, source=info,
                                                preset="ultrafast", **kw) as w:
        for f in r.frames():
            w.write(255 - f.image, f.pts)
    return out


def test_audio_packets_are_copied_byte_for_byte(tmp_path):
    src = tone_clip(str(tmp_path / "in.mp4"), 15, fps=15, audio_rate=22050)
    out = _transcode(src, str(tmp_path / "out.mp4"))
    a, b = _audio_packets(src), _audio_packets(out)
    assert len(a) > 5 and a == b
    si, oi = V.probe(src), V.probe(out)
    assert oi.audio_codec == si.audio_codec and oi.audio_rate == si.audio_rate
    assert oi.audio_duration == si.audio_duration


def test_audio_is_interleaved_not_appended(tmp_path):
    src = tone_clip(str(tmp_path / "in.mp4"), 30, fps=10)
    out = _transcode(src, str(tmp_path / "out.mp4"))
    with av.open(out) as c:
        order = [p.stream.type for p in c.demux() if p.size]
    first_audio = order.index("audio")
    assert first_audio < len(order) // 2  # audio starts within the first half of the file


def test_audio_can_be_dropped(tmp_path):
    src = tone_clip(str(tmp_path / "in.mp4"), 5)
    out = _transcode(src, str(tmp_path / "out.mp4"), copy_audio=False)
    assert not V.probe(out).has_audio


def test_audio_longer_than_video_is_kept_whole(tmp_path):
    src = tone_clip(str(tmp_path / "in.mp4"), 10, fps=10)
    short = str(tmp_path / "short.mp4")
    info = V.probe(src)
    with V.VideoReader(src) as r, V.VideoWriter(short, 64, 48, fps=10, audio_from=src,
                                                preset="ultrafast") as w:
        for f in r.frames():
            w.write(f.image)
    assert _audio_packets(short) == _audio_packets(src)
    assert np.isclose(V.probe(short).audio_duration, info.audio_duration)
