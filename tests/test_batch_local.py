"""The local engine on three tiny clips, one of them broken: two outputs, one failure with its
reason in the report, exit status 1; a rerun skips the two finished clips."""

import json
import os

from batch_clips import SMALL, batch, broken_clip, face_clip, pool  # noqa: F401 (fixture)
from jaxwarp import video as V


def _rows(out):
    rep = json.loads((out / "report.json").read_text())
    return rep, {os.path.basename(r["input"]): r for r in rep["rows"]}


def test_two_outputs_one_failure_then_a_rerun_skips_the_two(pool, tmp_path):  # noqa: F811
    card = tmp_path / "card"
    card.mkdir()
    face_clip(card / "a.mp4", seed=0)
    face_clip(card / "b.mp4", seed=3, centre=(0.7, 0.3))
    broken_clip(card / "c.mp4")
    out = tmp_path / "fixed"
    assert batch([str(card), "--out-dir", str(out)] + SMALL, pool) == 1
    assert sorted(os.listdir(out)) == ["a.mp4", "b.mp4", "manifest.json", "report.csv",
                                       "report.json"]
    rep, rows = _rows(out)
    assert rep["engine"] == "local" and rep["workers"] == 2
    assert rep["videos"] == {"done": 2, "skipped": 0, "failed": 1, "interrupted": 0}
    assert rows["c.mp4"]["status"] == "failed"
    assert rows["c.mp4"]["error"].startswith(f"cannot read {card / 'c.mp4'}")
    for name in ("a.mp4", "b.mp4"):
        r = rows[name]
        assert (r["status"], r["frames_in"], r["frames_out"], r["faces_seen"]) == \
            ("done", 8, 8, 1)
        assert r["video_fps"] == 24 and r["worker"].startswith("local/")
        assert r["face_displacement_px"] > 0.05  # the faces were corrected
        info = V.probe(str(out / name), exact_count=True)
        assert info.frame_count == 8 and info.has_audio and (info.width, info.height) == (96, 72)
    assert "a.mp4,done" in (out / "report.csv").read_text().replace(str(out) + "/", "")

    before = {n: os.stat(out / n).st_mtime_ns for n in ("a.mp4", "b.mp4")}
    assert batch([str(card), "--out-dir", str(out)] + SMALL, pool) == 1
    rep, rows = _rows(out)
    assert {n: (r["status"], r["reason"]) for n, r in rows.items()} == {
        "a.mp4": ("skipped", "done before"), "b.mp4": ("skipped", "done before"),
        "c.mp4": ("failed", "failed before")}
    assert rows["a.mp4"]["frames_out"] == 8  # a skipped row repeats the run that made it
    assert {n: os.stat(out / n).st_mtime_ns for n in ("a.mp4", "b.mp4")} == before
