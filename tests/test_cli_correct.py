"""`jaxwarp correct` on small generated mp4 files with audio: count, fps, size, audio, rotation."""

import os

import av
import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.cli import main
from jaxwarp.testing import tone_clip

FAST = ["-q", "--x264-preset", "ultrafast"]


@pytest.fixture
def clip(tmp_path):
    return tone_clip(str(tmp_path / "in.mp4"), 10, width=64, height=48, fps=24)


def _audio(path):
    with av.open(path) as c:
        return [bytes(p) for p in c.demux(c.streams.audio[0]) if p.size]


@pytest.mark.parametrize("method", ["perspective", "stereographic", "pannini", "mercator",
                                    "zorin-barr"])
def test_global_methods_keep_count_fps_size_and_audio(clip, tmp_path, method):
    out = str(tmp_path / f"{method}.mp4")
    assert main(["correct", clip, out, "--fov", "110", "--method", method] + FAST) == 0
    si, oi = V.probe(clip), V.probe(out, exact_count=True)
    assert oi.frame_count == si.frame_count == 10
    assert oi.fps == si.fps and (oi.width, oi.height) == (si.width, si.height)
    assert oi.has_audio and oi.audio_duration == pytest.approx(si.audio_duration)
    assert _audio(out) == _audio(clip)
    assert oi.duration == pytest.approx(si.duration, abs=1 / 24)
    assert sorted(os.listdir(tmp_path)) == sorted(["in.mp4", f"{method}.mp4"])


def test_stereographic_changes_the_picture_and_strength_zero_does_not(clip, tmp_path):
    a, b = str(tmp_path / "a.mp4"), str(tmp_path / "b.mp4")
    main(["correct", clip, a, "--fov", "120", "--method", "stereographic", "--crf", "0"] + FAST)
    main(["correct", clip, b, "--fov", "120", "--method", "stereographic", "--strength", "0",
          "--crf", "0"] + FAST)
    src, out_a, out_b = V.read_video(clip), V.read_video(a), V.read_video(b)
    diff = lambda x, y: np.abs(x.astype(int) - y.astype(int)).mean()  # noqa: E731
    assert diff(out_b, src) < 2.0
    assert diff(out_a, src) > 3 * diff(out_b, src)


@pytest.mark.parametrize("rotation", [90, -90])
def test_rotation_is_kept(tmp_path, rotation):
    src = tone_clip(str(tmp_path / "rot.mp4"), 4, width=64, height=48, rotation=rotation)
    out = str(tmp_path / "out.mov")
    assert main(["correct", src, out, "--fov", "100", "--method", "pannini"] + FAST) == 0
    oi = V.probe(out)
    assert oi.rotation == rotation and (oi.width, oi.height) == (64, 48)
    assert oi.frame_count == 4 and oi.has_audio


def test_side_by_side_video_is_the_demos_labelled_pair(clip, tmp_path):
    from jaxwarp.debug import SBS_GAP, comparison_pair

    out = str(tmp_path / "out.mp4")
    assert main(["correct", clip, out, "--fov", "100", "--method", "mercator", "--crf", "0",
                 "--side-by-side"] + FAST) == 0
    sbs = str(tmp_path / "out_side_by_side.mp4")
    si = V.probe(sbs)
    assert (si.width, si.height) == (128 + SBS_GAP, 48) and si.frame_count == 10 and si.has_audio
    got = V.read_video(sbs).astype(int)
    want = np.stack([comparison_pair(a, b, "mercator")
                     for a, b in zip(V.read_video(clip), V.read_video(out))]).astype(int)
    assert np.abs(got - want).mean() < 3  # coding noise only
    assert got[:, :, 64:64 + SBS_GAP].min() > 200  # the divider
    assert (np.abs(got - np.concatenate([V.read_video(clip), np.zeros((10, 48, SBS_GAP, 3),
                                         np.uint8) + 255, V.read_video(out)], 2)) > 60).any()


def test_image_sequence_to_video_and_folder(tmp_path):
    from PIL import Image

    d = tmp_path / "seq"
    d.mkdir()
    for i in range(5):
        Image.fromarray(np.full((48, 64, 3), 40 * i, np.uint8)).save(d / f"{i:03d}.png")
    out = str(tmp_path / "seq.mp4")
    assert main(["correct", str(d), out, "--fov", "100", "--method", "stereographic",
                 "--fps", "12"] + FAST) == 0
    info = V.probe(out)
    assert info.frame_count == 5 and info.fps == 12 and not info.has_audio
    outdir = tmp_path / "outseq"
    assert main(["correct", str(d / "%03d.png"), str(outdir), "--fov", "100", "--method",
                 "stereographic"] + FAST) == 0
    assert sorted(os.listdir(outdir)) == [f"{i:03d}.png" for i in range(5)]


def test_photo_with_exif_focal(tmp_path):
    from PIL import Image

    img = Image.fromarray(np.random.default_rng(0).integers(0, 255, (60, 80, 3), np.uint8))
    exif = Image.Exif()
    exif.get_ifd(0x8769)[0xA405] = 14  # FocalLengthIn35mmFilm
    p = str(tmp_path / "photo.jpg")
    img.save(p, exif=exif.tobytes())
    out = str(tmp_path / "photo_out.jpg")
    assert main(["correct", p, out, "--method", "stereographic", "-q"]) == 0
    assert V.read_image(out).shape == (60, 80, 3)
