"""10-bit input stays 10-bit where the encoder can write it (libx264, libx265), with its precision
when the frames come as uint16; where it cannot, one warning says so."""

import warnings

import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip

W, H = 256, 16
# A grey ramp over 128 ten-bit levels: 8 bits hold 32 of them.
LEVELS = (400 + np.arange(W) // 2).astype(np.uint16)


def _has(codec, fmt):
    import av

    try:
        return fmt in {f.name for f in av.codec.Codec(codec, "w").video_formats}
    except Exception:
        return False


needs_x264_10 = pytest.mark.skipif(not _has("libx264", "yuv420p10le"),
                                   reason="this FFmpeg's libx264 has no 10-bit format")


def _ramp_frames(n=3):
    img = np.repeat(np.repeat((LEVELS << 6)[None, :, None], H, 0), 3, 2)
    return [img.copy() for _ in range(n)]


def _levels(frame16):
    """Distinct values along the middle row of a decoded 16-bit grey frame."""
    return len(np.unique(frame16[H // 2, :, 1] >> 6))


@pytest.fixture(scope="module")
def src10(tmp_path_factory):
    if not _has("libx264", "yuv420p10le"):
        pytest.skip("this FFmpeg's libx264 has no 10-bit format")
    p = str(tmp_path_factory.mktemp("b10") / "in10.mp4")
    return tone_clip(p, _ramp_frames(), width=W, height=H, pix_fmt="yuv420p10le", crf=0,
                     preset="ultrafast")


def _transcode(src, out, dtype, **kw):
    info = V.probe(src)
    with V.VideoReader(src, dtype=dtype) as r, V.VideoWriter(
            out, info.width, info.height, source=info, crf=0, preset="ultrafast", **kw) as w:
        for f in r.frames():
            w.write(f.image, f.pts)
    return V.probe(out)


def test_probe_and_reader_see_ten_bits(src10):
    info = V.probe(src10)
    assert info.bit_depth == 10 and info.pix_fmt == "yuv420p10le"
    frames = V.read_video(src10, dtype=np.uint16)
    assert frames.dtype == np.uint16 and frames.shape == (3, H, W, 3)
    assert _levels(frames[0]) > 100  # an 8-bit path would leave at most 33
    assert V.read_video(src10).dtype == np.uint8


@needs_x264_10
def test_ten_bit_input_stays_ten_bit_with_its_precision(src10, tmp_path):
    out = str(tmp_path / "out.mp4")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        oi = _transcode(src10, out, np.uint16)
    assert oi.pix_fmt == "yuv420p10le" and oi.bit_depth == 10
    assert _levels(V.read_video(out, dtype=np.uint16)[1]) > 100


@needs_x264_10
def test_eight_bit_frames_into_a_ten_bit_output_warn_once(src10, tmp_path):
    with pytest.warns(V.VideoWarning, match="8-bit") as rec:
        oi = _transcode(src10, str(tmp_path / "out.mkv"), np.uint8)
    assert len(rec) == 1 and oi.bit_depth == 10


@needs_x264_10
def test_an_encoder_without_ten_bits_warns_once_and_writes_eight(src10, tmp_path):
    assert not _has("mpeg4", "yuv420p10le")
    with pytest.warns(V.VideoWarning, match="written as 8-bit") as rec:
        oi = _transcode(src10, str(tmp_path / "out.mp4"), np.uint16, codec="mpeg4")
    assert len(rec) == 1 and oi.bit_depth == 8 and oi.codec == "mpeg4"


def test_eight_bit_input_stays_eight_bit_without_a_word(tmp_path):
    src = tone_clip(str(tmp_path / "in.mp4"), 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        oi = _transcode(src, str(tmp_path / "out.mp4"), np.uint8)
    assert oi.pix_fmt == "yuv420p" and oi.bit_depth == 8


def test_pick_pix_fmt():
    assert V.pick_pix_fmt("libx264", 64, 48, 8) == ("yuv420p", 8)
    assert V.pick_pix_fmt("libx264", 65, 48, 8) == ("yuv444p", 8)
    if _has("libx264", "yuv420p10le"):
        assert V.pick_pix_fmt("libx264", 64, 48, 10) == ("yuv420p10le", 10)
    if _has("libx265", "yuv420p12le"):
        assert V.pick_pix_fmt("libx265", 64, 48, 12) == ("yuv420p12le", 12)
    assert V.pick_pix_fmt("mpeg4", 64, 48, 10) == ("yuv420p", 8)


@needs_x264_10
def test_cli_keeps_a_ten_bit_input_ten_bit(src10, tmp_path, capsys):
    from jaxwarp.cli import main

    out = str(tmp_path / "out.mp4")
    assert main(["correct", src10, out, "--fov", "100", "--method", "pannini", "-q",
                 "--x264-preset", "ultrafast"]) == 0
    err = capsys.readouterr().err  # the CLI's frames are 8-bit today: it says so, in one line
    assert [ln for ln in err.splitlines() if ln.startswith("jaxwarp: warning:") and "8-bit" in ln]
    assert V.probe(out).bit_depth == 10
