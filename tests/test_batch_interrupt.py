"""Ctrl-C during a batch stops the workers and leaves no partial files: exit status 130, every
video in DIR is complete and recorded as done, nothing else is left behind."""

import json
import os
import signal
import subprocess
import sys
import time

import jaxwarp
from batch_clips import SMALL, face_clip, use_compile_cache
from jaxwarp import video as V


def _partials(folder):
    return [os.path.join(r, f) for r, _, fs in os.walk(folder) for f in fs
            if ".partial-" in f or f.endswith(".tmp")]


def test_ctrl_c_leaves_no_partial_files(tmp_path, request, monkeypatch):
    use_compile_cache(request, monkeypatch)
    d = tmp_path / "card"
    d.mkdir()
    for k in range(3):
        face_clip(d / f"v{k}.mp4", frames=24, seed=k)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(jaxwarp.__file__)))
    # A new session, so that the signal goes to the batch and its workers as Ctrl-C's does.
    p = subprocess.Popen([sys.executable, "-m", "jaxwarp", "batch", str(d), "--out-dir", str(out),
                          "--workers", "2"] + SMALL, env=env, start_new_session=True,
                         stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while not _partials(out) and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.05)
        assert _partials(out), "no video was in flight"
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert _partials(out) == []
    left = sorted(os.listdir(out))
    assert ".jaxwarp-batch" not in left
    manifest = json.loads((out / "manifest.json").read_text())["entries"] \
        if (out / "manifest.json").exists() else {}
    videos = [f for f in left if f.endswith(".mp4")]
    assert sorted(videos) == sorted(k for k, e in manifest.items() if e["status"] == "done")
    for v in videos:
        assert V.probe(str(out / v), exact_count=True).frame_count == 24
    rows = json.loads((out / "report.json").read_text())["rows"]
    assert "interrupted" in {r["status"] for r in rows}
    assert len(videos) < 3
