"""A split whose later segment perceives from a frame other than 0: with the default warm-up
(the perception's window) its lines, faces and so its meshes are a one-worker run's; a shorter
warm-up is raised to the window, with a warning."""

import json

import numpy as np
import pytest

from batch_clips import SMALL, batch, face_clip, meshes, pool  # noqa: F401 (fixture)
from jaxwarp.batch import plan_segments
from jaxwarp.batch._split import backfill_lead, detection_period, perception_window, split_warmup

N, SPLIT = 84, 54  # segments 0-53 and 54-83; the second perceives from frame 24


def test_the_warm_up_follows_the_perception_window():
    w = perception_window()
    assert w == 29 and split_warmup(None) == w and split_warmup(48) == 48
    with pytest.warns(UserWarning, match="shorter than the perception's window"):
        assert split_warmup(8) == w
    segs = plan_segments(N, SPLIT, w, detection_period())
    assert [s.perceive for s in segs] == [(0, 54), (24, 84)]
    # full mode follows late face tracks back 24 frames: a segment perceives on as far
    assert backfill_lead() == 24
    segs = plan_segments(N, SPLIT, w, detection_period(), backfill_lead())
    assert [s.perceive for s in segs] == [(0, 78), (24, 84)]
    assert [s.emit for s in segs] == [(0, 54), (54, 84)]


def test_split_perceived_after_a_real_warm_up_matches_one_worker(pool, tmp_path):  # noqa: F811
    src = face_clip(tmp_path / "long.mp4", frames=N, seed=1)
    one, split = tmp_path / "one", tmp_path / "split"
    assert batch([src, "--out-dir", str(one), "--save-meshes"] + SMALL, pool) == 0
    assert batch([src, "--out-dir", str(split), "--save-meshes", "--split", str(SPLIT)]
                 + SMALL, pool) == 0
    row = json.loads((split / "report.json").read_text())["rows"][0]
    assert (row["status"], row["segments"], row["frames_out"]) == ("done", 2, N)
    joined, ref = meshes(split / "long.mp4"), meshes(one / "long.mp4")
    assert joined.shape == ref.shape == (N, 7, 9, 2)
    # the target is 0.05 px; the lines are the same, so the meshes are too (a tracker that
    # never forgot gave 0.048 px on this clip, with the same plan)
    assert np.abs(joined - ref).max() <= 1e-4


def test_a_longer_backfill_perceives_further_past_the_segment():
    assert backfill_lead(40) == 40 and backfill_lead(0) == 0
    segs = plan_segments(N, SPLIT, perception_window(), detection_period(), backfill_lead(0))
    assert [s.perceive for s in segs] == [(0, 54), (24, 84)]
