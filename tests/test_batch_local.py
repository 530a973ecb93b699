"""The local engine on three tiny clips, one of them broken: two outputs, one failure with its
reason in the report, exit status 1; a rerun skips the finished clips and redoes a changed one."""

import json
import os

import pytest

from batch_clips import SMALL, broken_clip, face_clip, use_compile_cache
from jaxwarp import video as V
from jaxwarp.cli import main


@pytest.fixture
def clips(tmp_path, request, monkeypatch):
    use_compile_cache(request, monkeypatch)
    d = tmp_path / "card"
    d.mkdir()
    face_clip(d / "a.mp4", seed=0)
    face_clip(d / "b.mp4", seed=1, centre=(0.75, 0.6))
    broken_clip(d / "c.mp4")
    return d


def _rows(out):
    rep = json.loads((out / "report.json").read_text())
    return rep, {os.path.basename(r["input"]): r for r in rep["rows"]}


def test_two_outputs_one_failure_then_a_rerun_skips_and_redoes(clips, tmp_path):
    out = tmp_path / "fixed"
    assert main(["batch", str(clips), "--out-dir", str(out), "--workers", "2"] + SMALL) == 1
    assert sorted(os.listdir(out)) == ["a.mp4", "b.mp4", "manifest.json", "report.csv",
                                       "report.json"]
    rep, rows = _rows(out)
    assert rep["engine"] == "local" and rep["workers"] == 2
    assert rep["videos"] == {"done": 2, "skipped": 0, "failed": 1, "interrupted": 0}
    assert rows["c.mp4"]["status"] == "failed"
    assert rows["c.mp4"]["error"].startswith(f"cannot read {clips / 'c.mp4'}")
    for name in ("a.mp4", "b.mp4"):
        r = rows[name]
        assert (r["status"], r["frames_in"], r["frames_out"], r["faces_seen"]) == \
            ("done", 8, 8, 1)
        assert r["video_fps"] == 24 and r["engine"] == "local" and r["worker"].startswith("local/")
        assert r["face_displacement_px"] > 0.05  # the faces were corrected
        info = V.probe(str(out / name), exact_count=True)
        assert info.frame_count == 8 and info.has_audio and (info.width, info.height) == (96, 72)
    assert "a.mp4,done" in (out / "report.csv").read_text().replace(str(out) + "/", "")

    face_clip(clips / "b.mp4", seed=2, centre=(0.7, 0.3))  # b changes; a stays as it was
    before = os.stat(out / "a.mp4").st_mtime_ns
    assert main(["batch", str(clips), "--out-dir", str(out), "--workers", "1"] + SMALL) == 1
    rep, rows = _rows(out)
    assert {n: (r["status"], r["reason"]) for n, r in rows.items()} == {
        "a.mp4": ("skipped", "done before"), "b.mp4": ("done", "changed"),
        "c.mp4": ("failed", "failed before")}
    assert os.stat(out / "a.mp4").st_mtime_ns == before
