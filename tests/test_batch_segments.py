"""A long video split into overlapping segments across workers: the plan, and the joined output
(all frames, the audio) whose meshes match a one-worker run to <= 0.05 px."""

import numpy as np
import pytest

from batch_clips import SMALL, face_clip, meshes, use_compile_cache
from jaxwarp import video as V
from jaxwarp.batch import Segment, Task, Worker, plan_segments
from jaxwarp.cli import build_parser, main

TOL_PX = 0.05


def test_plan_aligns_segments_and_overlaps_them():
    assert plan_segments(256, 64, 128, 64, 64) == [
        Segment(0, (0, 128), (0, 64)), Segment(1, (0, 192), (64, 128)),
        Segment(2, (0, 256), (128, 192)), Segment(3, (64, 256), (192, 256))]
    # lengths and warm-up round up to the alignment; a short tail joins the segment before
    assert plan_segments(100, 30, 5, 8, 3) == [
        Segment(0, (0, 35), (0, 32)), Segment(1, (24, 67), (32, 64)),
        Segment(2, (56, 100), (64, 100))]
    assert plan_segments(90, 64, 64, 64, 64) == [Segment(0, (0, 90), (0, 90))]
    with pytest.raises(ValueError):
        plan_segments(10, 0, 0, 1, 0)


def test_split_video_matches_one_worker(tmp_path, request, monkeypatch):
    use_compile_cache(request, monkeypatch)
    src = face_clip(tmp_path / "long.mp4", frames=256, seed=0)
    args = build_parser().parse_args(["correct", src, str(tmp_path / "one.mp4")] + SMALL)
    options = {k: v for k, v in vars(args).items() if k not in ("input", "output", "func")}
    options["set"] = dict(options["set"])
    one = Worker("one", "inline").run(Task("long.mp4", src, str(tmp_path / "one.mp4"), options,
                                           meshes=str(tmp_path / "one.npy")))
    assert one.status == "done", one.error
    out = tmp_path / "out"
    assert main(["batch", src, "--out-dir", str(out), "--workers", "2", "--split", "64",
                 "--split-warmup", "128", "--save-meshes"] + SMALL) == 0
    joined, single = meshes(out / "long.mp4"), np.load(tmp_path / "one.npy")
    assert joined.shape == single.shape == (256, 7, 9, 2)
    assert np.abs(joined - single).max() > 0  # the segments were solved apart
    assert np.linalg.norm(joined - single, axis=-1).max() <= TOL_PX
    info, si = V.probe(str(out / "long.mp4"), exact_count=True), V.probe(src)
    assert info.frame_count == 256 and info.has_audio
    assert info.duration == pytest.approx(si.duration, abs=1 / 24)
    assert len(V.read_video(str(out / "long.mp4"))) == 256
