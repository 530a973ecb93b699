"""Rotation metadata: read, kept on output, and `upright` frames match FFmpeg's display."""

import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip


def _marker_frame():
    img = np.zeros((48, 64, 3), np.uint8)
    img[:16, :16] = 255  # a white block in the top-left corner of the stored frame
    return img


@pytest.mark.parametrize("rotation", [90, -90, 180])
def test_rotation_is_read_and_kept(tmp_path, rotation):
    src = tone_clip(str(tmp_path / "in.mp4"), [_marker_frame()] * 3, rotation=rotation)
    info = V.probe(src)
    assert info.rotation == rotation
    assert info.display_size == ((48, 64) if rotation % 180 else (64, 48))
    out = str(tmp_path / "out.mp4")
    with V.VideoReader(src, upright=True) as r:
        w, h = r.size
        with V.VideoWriter(out, w, h, source=info, upright=True) as wr:
            for f in r.frames():
                assert f.image.shape == (h, w, 3)
                wr.write(f.image, f.pts)
    oi = V.probe(out)
    assert oi.rotation == rotation
    # Storage layout is the input's: the marker is still top-left in the stored frames.
    stored = V.read_video(out)[0]
    assert stored[:16, :16].mean() > 200 and stored[32:, 48:].mean() < 50


def test_upright_turns_counter_clockwise_as_ffmpeg_displays():
    img = _marker_frame()
    # rotation 90 (CCW): the stored top-left corner is shown bottom-left.
    up = V.upright(img, 90)
    assert up.shape == (64, 48, 3)
    assert up[-16:, :16].mean() > 200
    # -90 (clockwise, a phone held upright): it is shown top-right.
    up = V.upright(img, -90)
    assert up[:16, -16:].mean() > 200
    for rot in (0, 90, 180, -90):
        assert np.array_equal(V.to_storage(V.upright(img, rot), rot), img)
