"""Focal length from the command line: flags, per-frame focal files, metadata."""

import math

import numpy as np
import pytest

from jaxwarp.cli import CLIError, build_parser, focal_from_args, read_focal_file
from jaxwarp.projection import focal_from_35mm, focal_from_fov

H, W = 1080, 1920


def _args(*argv):
    return build_parser().parse_args(["correct", "a.mp4", "b.mp4", *argv])


@pytest.mark.parametrize("argv, expected", [
    (["--fov", "103"], focal_from_fov(103, H, W)),
    (["--focal-px", "812.5"], 812.5),
    (["--focal-35mm", "16"], focal_from_35mm(16, H, W)),
])
def test_the_three_ways_to_give_the_focal(argv, expected):
    f, src = focal_from_args(_args(*argv), H, W)
    assert f == pytest.approx(expected) and argv[0] in src


def test_diagonal_fov_round_trip():
    f, _ = focal_from_args(_args("--fov", "90"), H, W)
    assert 2 * math.degrees(math.atan(0.5 * math.hypot(W, H) / f)) == pytest.approx(90)


def test_no_focal_gives_none():
    assert focal_from_args(_args(), H, W)[0] is None


def test_plain_focal_file_holds_its_last_value(tmp_path):
    p = tmp_path / "f.txt"
    p.write_text("800\n810\n# comment\n820  # zoom\n")
    assert list(read_focal_file(str(p), 5, H, W)) == [800, 810, 820, 820, 820]


def test_pairs_are_interpolated_and_units_converted(tmp_path):
    p = tmp_path / "f.csv"
    p.write_text("frame,fov\n0,100\n4,80\n")
    f = read_focal_file(str(p), 6, H, W)
    fovs = [2 * math.degrees(math.atan(0.5 * math.hypot(W, H) / v)) for v in f]
    assert fovs[0] == pytest.approx(100) and fovs[4] == pytest.approx(80)
    assert fovs[5] == pytest.approx(80)
    assert f[0] < f[2] < f[4]
    assert np.isclose(f[2], (f[0] + f[4]) / 2)
    g = read_focal_file(str(p), 6, H, W, unit="px")  # the header wins over the default
    assert np.allclose(f, g)


@pytest.mark.parametrize("text, words", [
    ("", "no values"), ("abc\n", "not a number"), ("1 2 3\n", "expected"),
    ("0 100\n500\n", "mixes"), ("-5\n", "positive"),
])
def test_bad_focal_files(tmp_path, text, words):
    p = tmp_path / "f.txt"
    p.write_text(text)
    with pytest.raises(CLIError, match=words):
        read_focal_file(str(p), 3, H, W)


def test_missing_focal_file(tmp_path):
    with pytest.raises(CLIError, match="cannot read focal file"):
        read_focal_file(str(tmp_path / "none.txt"), 3, H, W)


def test_metadata_35mm_focal_is_used_for_videos():
    from jaxwarp.video import VideoInfo
    from fractions import Fraction

    info = VideoInfo("x.mov", W, H, Fraction(30), Fraction(1, 600), 1, True, 1.0, 0, "h264",
                     "yuv420p", None, "mov",
                     metadata={"com.apple.quicktime.camera.focal_length.35mm_equivalent": "13"})
    f, src = focal_from_args(_args(), H, W, info=info)
    assert f == pytest.approx(focal_from_35mm(13, H, W)) and "metadata" in src
