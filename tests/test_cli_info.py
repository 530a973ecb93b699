"""`jaxwarp info` and the help texts."""

import numpy as np
import pytest

from jaxwarp.cli import main
from jaxwarp.testing import tone_clip


def test_info_of_a_video(tmp_path, capsys):
    clip = tone_clip(str(tmp_path / "in.mp4"), 5, width=64, height=48, fps=12, rotation=90)
    assert main(["info", clip]) == 0
    out = capsys.readouterr().out
    assert "64x48" in out and "rotation 90 deg" in out and "5 frames" in out
    assert "12.000 fps" in out and "audio: aac" in out


def test_info_of_a_photo_with_its_exif_focal(tmp_path, capsys):
    from PIL import Image

    exif = Image.Exif()
    exif.get_ifd(0x8769)[0xA405] = 14  # FocalLengthIn35mmFilm
    p = str(tmp_path / "photo.jpg")
    Image.fromarray(np.zeros((60, 80, 3), np.uint8)).save(p, exif=exif.tobytes())
    assert main(["info", p]) == 0
    out = capsys.readouterr().out
    assert "photo 80x60" in out and "focal:" in out and "diagonal FOV" in out


@pytest.mark.parametrize("argv, words", [
    (["correct", "--help"], ["IN ", "OUT ", "{default,paper}", "--allow-truncated",
                             "--debug-every", "exit status", "130"]),
    (["demo", "--help"], ["--mode {full,window,sequential,per_frame}", "--strength",
                          "{default,paper}", "no network"]),
    (["info", "--help"], ["IN ", "focal length"]),
])
def test_help_texts(capsys, argv, words):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for w in words:
        assert w in text, w
