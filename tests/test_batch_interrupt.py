"""Ctrl-C during a batch stops the workers and leaves no partial files: exit status 130, every
video in DIR is complete and recorded as done, nothing else is left behind."""

import json
import os
import signal
import subprocess
import sys
import time

import jaxwarp
from batch_clips import CACHE_ENV, SMALL, cache_dir, face_clip
from jaxwarp import video as V


def _partials(folder):
    return [os.path.join(r, f) for r, _, fs in os.walk(folder) for f in fs
            if ".partial-" in f or f.endswith(".tmp")]


def test_ctrl_c_leaves_no_partial_files(tmp_path, request):
    d = tmp_path / "card"
    d.mkdir()
    for k in range(4):
        face_clip(d / f"v{k}.mp4", seed=k)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(jaxwarp.__file__)),
               **{CACHE_ENV: cache_dir(request.config)})
    # A new session, so that the signal goes to the batch and its worker as Ctrl-C's does.
    p = subprocess.Popen([sys.executable, "-m", "jaxwarp", "batch", str(d), "--out-dir",
                          str(out), "--workers", "1"] + SMALL, env=env, start_new_session=True,
                         stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120  # one video done and the next in flight

        def ready():
            return _partials(out) and any(f.endswith(".mp4") and not f.startswith(".")
                                          for f in os.listdir(out))

        while not ready() and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.01)
        assert ready(), "no video was in flight after one was done"
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert _partials(out) == []
    left = sorted(os.listdir(out))
    assert ".jaxwarp-batch" not in left
    manifest = json.loads((out / "manifest.json").read_text())["entries"]
    videos = [f for f in left if f.endswith(".mp4") and not f.startswith(".")]
    assert sorted(videos) == sorted(k for k, e in manifest.items() if e["status"] == "done")
    for v in videos:
        assert V.probe(str(out / v), exact_count=True).frame_count == 8
    rows = json.loads((out / "report.json").read_text())["rows"]
    assert "interrupted" in {r["status"] for r in rows}
    assert 1 <= len(videos) < 4
