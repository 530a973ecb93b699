"""Outputs get the permissions the umask gives (not the 0600 of a private temporary file), also
where they replace an existing file: videos, photos and the side-by-side video."""

import os
import stat

import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip


@pytest.fixture
def umask():
    old = os.umask(0o022)
    try:
        yield lambda m: os.umask(m)
    finally:
        os.umask(old)


def _mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_video_gets_the_umask_permissions(tmp_path, umask, mask):
    umask(mask)
    out = str(tmp_path / "v.mp4")
    V.write_frames_as_video(out, np.zeros((2, 16, 16, 3), np.uint8), fps=10, preset="ultrafast")
    assert _mode(out) == 0o666 & ~mask


@pytest.mark.parametrize("ext", [".png", ".jpg"])
def test_image_gets_the_umask_permissions(tmp_path, umask, ext):
    umask(0o027)
    out = str(tmp_path / f"i{ext}")
    V.write_image(out, np.zeros((8, 8, 3), np.uint8))
    assert _mode(out) == 0o640


@pytest.mark.parametrize("old_mode", [0o644, 0o600])
def test_replacing_a_file_gives_the_umask_permissions(tmp_path, umask, old_mode):
    umask(0o022)
    video, image = tmp_path / "v.mkv", tmp_path / "i.png"
    for p in (video, image):
        p.write_bytes(b"old")
        os.chmod(p, old_mode)
    V.write_frames_as_video(str(video), np.zeros((2, 16, 16, 3), np.uint8), fps=10,
                            preset="ultrafast")
    V.write_image(str(image), np.zeros((8, 8, 3), np.uint8))
    assert _mode(video) == _mode(image) == 0o644
    assert video.read_bytes() != b"old" and image.read_bytes() != b"old"


def test_cli_output_and_side_by_side_get_the_umask_permissions(tmp_path, umask):
    from jaxwarp.cli import main

    clip = tone_clip(str(tmp_path / "in.mp4"), 3, width=32, height=24)
    umask(0o002)
    out, sbs = str(tmp_path / "out.mp4"), str(tmp_path / "sbs.mp4")
    assert main(["correct", clip, out, "--fov", "100", "--method", "pannini", "-q",
                 "--x264-preset", "ultrafast", "--side-by-side", sbs]) == 0
    assert _mode(out) == _mode(sbs) == 0o664
