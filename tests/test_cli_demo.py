"""`jaxwarp demo`: input, output and side-by-side videos and a before/after image, offline.

Runs on a stand-in scene and core (the real ones are tested by their own suites); it checks the
files the README points at and that the scene's faces, masks and lines reach the core."""

import os
import sys
import types

import numpy as np
import pytest

import cli_fakes
from jaxwarp import video as V
from jaxwarp.cli import main


@pytest.fixture
def scene(monkeypatch):
    cli_fakes.install(monkeypatch)
    n, h, w = 8, 48, 64
    frames = np.zeros((n, h, w, 3), np.uint8)
    frames[:, :, 20:22] = 255
    sc = types.SimpleNamespace(
        frames=frames, focal=60.0, fps=12,
        faces=[[(1, 5.0, 5.0, 20.0, 20.0)] for _ in range(n)],
        masks=np.zeros((n, h, w), bool), lines=[np.array([[0.0, 40, 60, 40]])] * n)
    mod = types.ModuleType("jaxwarp.synthetic")
    mod.make_scene = lambda **kw: sc
    monkeypatch.setitem(sys.modules, "jaxwarp.synthetic", mod)
    import jaxwarp

    monkeypatch.setattr(jaxwarp, "synthetic", mod, raising=False)
    got = {}
    real = cli_fakes.correct_video

    def spy(frames, focal, **kw):
        got.update(kw)
        return real(frames, focal, **kw)

    monkeypatch.setattr(jaxwarp, "correct_video", spy)
    return sc, got


def test_demo_writes_videos_and_still(scene, tmp_path, capsys):
    sc, got = scene
    d = tmp_path / "demo"
    assert main(["demo", "--out-dir", str(d), "-q"]) == 0
    printed = capsys.readouterr().out.split()
    assert set(os.path.basename(p) for p in printed) >= {"input.mp4", "output.mp4",
                                                        "side_by_side.mp4", "before_after.png"}
    for name in ("input.mp4", "output.mp4", "side_by_side.mp4"):
        info = V.probe(str(d / name))
        assert info.frame_count == 8 and info.has_audio and info.fps == 12
    assert V.probe(str(d / "side_by_side.mp4")).width == 128
    import cv2

    still = cv2.imread(str(d / "before_after.png"))
    assert still.shape == (48, 64 * 2 + 8, 3)
    # The scene's own faces, masks and lines went to the core (no detector in the demo).
    assert got["faces"] is sc.faces and got["masks"] is sc.masks and got["lines"] is sc.lines
    out = V.read_video(str(d / "output.mp4")).astype(float).mean(axis=(1, 3))
    assert np.all(np.abs(np.argmax(out, axis=1) - (20.5 + cli_fakes.SHIFT)) <= 0.5)
