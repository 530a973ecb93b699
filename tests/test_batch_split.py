"""A video split across workers (`--split`): its segments perceived apart, solved jointly,
rendered apart and joined. With the same perception (every segment's warm-up reaches back to
frame 0) the joined meshes are a one-worker run's; the output has every frame and the audio.
(A segment that perceives from a later frame: tests/test_batch_split_warmup.py; what a split
does to the meshes of a longer clip is measured by `python -m bench.batch --segments`.)"""

import json

import numpy as np
import pytest

from batch_clips import SMALL, batch, face_clip, meshes, pool  # noqa: F401 (fixture)
from jaxwarp import video as V


def test_split_video_with_the_same_perception_matches_one_worker(pool, tmp_path):  # noqa: F811
    src = face_clip(tmp_path / "long.mp4", seed=0)  # 8 frames: segments 0-2, 3-5, 6-7
    one, split = tmp_path / "one", tmp_path / "split"
    assert batch([src, "--out-dir", str(one), "--save-meshes"] + SMALL, pool) == 0
    assert batch([src, "--out-dir", str(split), "--save-meshes", "--split", "3"] + SMALL,
                 pool) == 0  # the default warm-up (the perception's window) reaches frame 0
    row = json.loads((split / "report.json").read_text())["rows"][0]
    assert (row["status"], row["segments"], row["frames_in"], row["frames_out"]) == \
        ("done", 3, 8, 8)
    single = json.loads((one / "report.json").read_text())["rows"][0]
    assert row["faces_seen"] == single["faces_seen"] == 1
    assert row["face_displacement_px"] == pytest.approx(single["face_displacement_px"])
    joined, ref = meshes(split / "long.mp4"), meshes(one / "long.mp4")
    assert joined.shape == ref.shape == (8, 7, 9, 2)
    assert np.abs(joined - ref).max() <= 1e-4
    info, si = V.probe(str(split / "long.mp4"), exact_count=True), V.probe(src)
    assert info.frame_count == 8 and info.has_audio
    assert info.duration == pytest.approx(si.duration, abs=1 / 24)
    assert len(V.read_video(str(split / "long.mp4"))) == 8
    assert sorted(p.name for p in split.iterdir()) == [
        "long.mp4", "long.mp4.meshes.npy", "manifest.json", "report.csv", "report.json"]
