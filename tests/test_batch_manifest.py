"""The batch manifest decides what a rerun does: skip what is done with the same input bytes and
settings, redo what is new, changed, failed before or lost its output."""

import json
import os

import pytest

from jaxwarp.batch import Job, Manifest, content_hash


@pytest.fixture
def job(tmp_path):
    src = tmp_path / "in.mp4"
    src.write_bytes(b"frames " * 100)
    (tmp_path / "out").mkdir()
    return Job("in.mp4", str(src), str(tmp_path / "out" / "in.mp4"))


def _finish(m, job, digest="s1", status="done"):
    d = m.decide(job, digest)
    if status == "done":
        with open(job.output, "wb") as fh:
            fh.write(b"out")
    m.record(job, d.sha256, {"fov": 100}, digest, {"status": status, "error": None})
    return d


def test_new_then_done_then_skipped_after_reload(job, tmp_path):
    out = tmp_path / "out"
    m = Manifest(str(out))
    d = _finish(m, job)
    assert (d.run, d.reason, d.sha256) == (True, "new", content_hash(job.input))
    assert (out / "manifest.log").exists()  # recorded at once, before any snapshot
    again = Manifest(str(out)).decide(job, "s1")
    assert (again.run, again.reason) == (False, "done")
    m.compact()
    assert not (out / "manifest.log").exists()
    saved = json.loads((out / "manifest.json").read_text())
    assert saved["entries"]["in.mp4"]["sha256"] == d.sha256
    assert saved["entries"]["in.mp4"]["settings"] == {"fov": 100}
    assert Manifest(str(out)).decide(job, "s1").reason == "done"


def test_a_torn_last_log_line_is_ignored(job, tmp_path):
    out = tmp_path / "out"
    _finish(Manifest(str(out)), job)
    with open(out / "manifest.log", "a") as fh:
        fh.write('{"key": "other.mp4", "entry": {"status": "do')  # killed mid-write
    m = Manifest(str(out))
    assert set(m.entries) == {"in.mp4"} and m.decide(job, "s1").reason == "done"


def test_changed_bytes_changed_settings_failed_missing_output_and_redo_run_again(job, tmp_path):
    out = str(tmp_path / "out")
    m = Manifest(out)
    _finish(m, job)
    assert m.decide(job, "s2").reason == "settings changed"
    assert m.decide(job, "s1", redo=True).reason == "redo"
    assert m.decide(job, "s1", also_needed=(job.output + ".meshes.npy",)).reason == \
        "output missing"
    os.remove(job.output)
    assert m.decide(job, "s1").reason == "output missing"
    _finish(m, job)
    with open(job.input, "ab") as fh:  # same name, new bytes
        fh.write(b"more")
    assert Manifest(out).decide(job, "s1").reason == "changed"
    m2 = Manifest(out)
    _finish(m2, job, status="failed")
    assert Manifest(out).decide(job, "s1").reason == "failed before"


def test_an_unreadable_input_raises_oserror(tmp_path):
    m = Manifest(str(tmp_path))
    with pytest.raises(OSError):
        m.decide(Job("x.mp4", str(tmp_path / "x.mp4"), str(tmp_path / "o" / "x.mp4")), "s")


def test_a_foreign_manifest_json_is_refused(tmp_path):
    (tmp_path / "manifest.json").write_text('{"something": "else"}')
    with pytest.raises(ValueError, match="not a jaxwarp batch manifest"):
        Manifest(str(tmp_path))
    (tmp_path / "manifest.json").write_text("{broken")
    with pytest.raises(ValueError, match="cannot read the batch manifest"):
        Manifest(str(tmp_path))
