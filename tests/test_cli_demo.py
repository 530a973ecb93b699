"""`jaxwarp demo`: the real scene and correction, small (--size, --frames, --set): input, output
and side-by-side videos, the before/after still and the other figures, offline."""

import os

import numpy as np

from jaxwarp import video as V
from jaxwarp.cli import main


def test_demo_writes_videos_and_stills(tmp_path, capsys):
    d = tmp_path / "demo"
    assert main(["demo", "--out-dir", str(d), "-q", "--size", "160x120", "--frames", "4",
                 "--set", "rows=13", "--set", "cols=17"]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(os.path.basename(p) for p in printed) == sorted(
        ["input.mp4", "output.mp4", "side_by_side.mp4", "before_after.png", "comparisons.png",
         "similarity.png", "overlay.png"])
    for name in ("input.mp4", "output.mp4", "side_by_side.mp4"):
        info = V.probe(str(d / name))
        assert info.frame_count == 4 and info.has_audio
    assert V.probe(str(d / "side_by_side.mp4")).width == 2 * 160 + 4  # labels and a divider
    import cv2

    assert cv2.imread(str(d / "before_after.png")).shape == (120, 160 * 2 + 8, 3)
    a, b = V.read_video(str(d / "input.mp4")), V.read_video(str(d / "output.mp4"))
    assert (np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > 40).mean() > 0.005
