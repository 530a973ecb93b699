"""examples/stream.py, the frame-by-frame pipeline: every frame out, corrected, with the audio."""

import importlib.util
import os

import numpy as np

from jaxwarp import video
from jaxwarp.synthetic import make_scene
from jaxwarp.testing import tone_clip

EXAMPLE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples",
                       "stream.py")


def _example():
    spec = importlib.util.spec_from_file_location("jaxwarp_example_stream", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_stream_example_keeps_every_frame_and_the_audio(tmp_path):
    # the command-line tests' clip and mesh (a 7 x 9 mesh: the compile is shared)
    scene = make_scene(160, 120, 7, heads=2, fov=105.0, seed=0, head_size=(200, 240), motion=0.3)
    src = tone_clip(str(tmp_path / "in.mp4"), list(scene.frames), width=160, height=120)
    dst = str(tmp_path / "out.mp4")
    n = _example().correct_stream(src, dst, fov=105.0, lookahead=2, rows=7, cols=9)
    si, oi = video.probe(src), video.probe(dst, exact_count=True)
    assert n == oi.frame_count == si.frame_count == 7
    assert oi.fps == si.fps and oi.display_size == si.display_size
    assert oi.has_audio and abs(oi.audio_duration - si.audio_duration) < 1e-3
    a, b = video.read_video(src), video.read_video(dst)
    # the faces and the lines near them moved: pixels that change by more than 40 levels (coding
    # noise alone: about 3e-5 of them; here about 2 %)
    assert (np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > 40).mean() > 0.005
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".")]  # no partial file left
