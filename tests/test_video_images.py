"""Photos and image sequences: reading, writing, EXIF orientation and the EXIF focal length."""

import math
import os

import numpy as np
import pytest
from PIL import Image

from jaxwarp import video as V
from jaxwarp.projection import focal_from_35mm


def _jpeg(path, w=120, h=80, **tags):
    img = Image.fromarray(np.full((h, w, 3), 100, np.uint8))
    exif = Image.Exif()
    sub = exif.get_ifd(0x8769)
    for tag, value in tags.items():
        (exif if tag == "orientation" else sub)[{"orientation": 0x0112, "f35": 0xA405,
                                                 "f": 0x920A, "xres": 0xA20E, "yres": 0xA20F,
                                                 "unit": 0xA210}[tag]] = value
    img.save(path, exif=exif.tobytes())
    return str(path)


def test_focal_from_35mm_equivalent(tmp_path):
    p = _jpeg(tmp_path / "a.jpg", f35=16)
    f, src = V.exif_focal_px(p)
    assert f == pytest.approx(focal_from_35mm(16, 80, 120))
    assert "35mm" in src.replace(" ", "")


def test_focal_from_focal_length_and_focal_plane_resolution(tmp_path):
    # 4 mm lens, 100 px per mm on the sensor: 400 px.
    p = _jpeg(tmp_path / "b.jpg", f=4.0, xres=100.0, yres=100.0, unit=4)
    f, _ = V.exif_focal_px(p)
    assert f == pytest.approx(400.0)


def test_focal_from_focal_length_and_given_sensor_width(tmp_path):
    p = _jpeg(tmp_path / "c.jpg", f=3.0)
    f, _ = V.exif_focal_px(p, sensor_width_mm=6.0)
    assert f == pytest.approx(3.0 * 120 / 6.0)


def test_no_exif_focal_gives_none(tmp_path):
    p = str(tmp_path / "d.png")
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(p)
    assert V.exif_focal_px(p) is None
    assert V.exif_focal_px(_jpeg(tmp_path / "e.jpg", f=3.0)) is None  # no sensor size


def test_read_image_applies_exif_orientation(tmp_path):
    p = _jpeg(tmp_path / "r.jpg", w=120, h=80, orientation=6)
    assert V.read_image(p).shape == (120, 80, 3)
    f, _ = V.exif_focal_px(_jpeg(tmp_path / "r2.jpg", w=120, h=80, orientation=6, f35=24))
    assert f == pytest.approx(focal_from_35mm(24, 120, 80))  # the diagonal does not change


def test_write_image_is_atomic_and_keeps_exif(tmp_path):
    src = _jpeg(tmp_path / "in.jpg", f35=20)
    out = str(tmp_path / "out.jpg")
    V.write_image(out, np.zeros((80, 120, 3), np.uint8), exif_from=src)
    assert sorted(os.listdir(tmp_path)) == ["in.jpg", "out.jpg"]
    assert V.exif_focal_px(out)[0] == pytest.approx(V.exif_focal_px(src)[0])


@pytest.mark.parametrize("spec", ["dir", "glob", "printf"])
def test_image_sequence_in_natural_order(tmp_path, spec):
    d = tmp_path / "frames"
    d.mkdir()
    for i in (1, 2, 10):
        Image.fromarray(np.full((6, 8, 3), i, np.uint8)).save(d / f"f{i}.png")
    arg = {"dir": str(d), "glob": str(d / "f*.png"), "printf": str(d / "f%d.png")}[spec]
    seq = V.ImageSequence(arg)
    assert len(seq) == 3 and (seq.width, seq.height) == (8, 6)
    assert [int(f[0, 0, 0]) for f in seq] == [1, 2, 10]


def test_missing_image_is_a_clear_error(tmp_path):
    with pytest.raises(V.VideoError, match="no such file"):
        V.read_image(str(tmp_path / "nope.jpg"))
    with pytest.raises(V.VideoError, match="no images"):
        V.ImageSequence(str(tmp_path / "*.png"))
