"""Decoding and encoding run with FFmpeg's frame and slice threads; a thread count of 1 gives the
same decoded frames, and a threaded encode the same video."""

import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip


@pytest.fixture
def clip(tmp_path):
    return tone_clip(str(tmp_path / "in.mp4"), 12, width=96, height=64, audio_rate=None)


def test_writer_uses_frame_and_slice_threads(tmp_path):
    with V.VideoWriter(str(tmp_path / "a.mp4"), 32, 32, 10, preset="ultrafast") as w:
        cc = w._vs.codec_context
        assert str(cc.thread_type).endswith("AUTO") and cc.thread_count == 0
        w.write(np.zeros((32, 32, 3), np.uint8))
    with V.VideoWriter(str(tmp_path / "b.mp4"), 32, 32, 10, threads=3) as w:
        assert w._vs.codec_context.thread_count == 3
        w.write(np.zeros((32, 32, 3), np.uint8))


def test_threaded_and_single_threaded_decode_agree(clip):
    a = [f.image for f in V.VideoReader(clip).frames()]
    b = [f.image for f in V.VideoReader(clip, threads=1).frames()]
    assert len(a) == len(b) == 12 and all(np.array_equal(x, y) for x, y in zip(a, b))


def test_threaded_and_single_threaded_encode_agree(clip, tmp_path):
    src = V.read_video(clip)
    outs = []
    for threads in (None, 1):
        out = str(tmp_path / f"t{threads}.mp4")
        V.write_frames_as_video(out, src, fps=30, crf=0, preset="ultrafast", threads=threads)
        outs.append(V.read_video(out))
    assert outs[0].shape == outs[1].shape == src.shape
    assert np.abs(outs[0].astype(int) - outs[1].astype(int)).mean() < 1.0


def test_bad_thread_count_is_refused(clip, tmp_path):
    with pytest.raises(ValueError, match="threads"):
        V.VideoReader(clip, threads=0)
    with pytest.raises(ValueError, match="threads"):
        V.VideoWriter(str(tmp_path / "x.mp4"), 32, 32, 10, threads=0)


def test_the_process_default_applies_where_no_count_is_given(clip, tmp_path):
    # a batch worker with one core sets 1 for the readers and writers it opens
    try:
        V.set_codec_threads(1)
        with V.VideoWriter(str(tmp_path / "c.mp4"), 32, 32, 10, preset="ultrafast") as w:
            assert w._vs.codec_context.thread_count == 1
            w.write(np.zeros((32, 32, 3), np.uint8))
        with V.VideoWriter(str(tmp_path / "d.mp4"), 32, 32, 10, threads=2) as w:
            assert w._vs.codec_context.thread_count == 2  # a given count wins
            w.write(np.zeros((32, 32, 3), np.uint8))
        assert V.VideoReader(clip)._threads == 1
        assert len(list(V.VideoReader(clip).frames())) == 12
    finally:
        V.set_codec_threads(None)
    assert V.VideoReader(clip)._threads is None
    for bad in (0, -1, True):
        with pytest.raises(ValueError, match="codec threads"):
            V.set_codec_threads(bad)
