"""Bad input to `jaxwarp batch`: a missing file, an unreadable file and a file without a video
stream are each a clear line in the report; an output folder that cannot be written and a Ray
address that cannot be reached are errors before any work, within seconds, naming the problem."""

import json
import time
from fractions import Fraction

import av
import numpy as np
import pytest

from batch_clips import SMALL, batch, broken_clip, pool  # noqa: F401 (fixture)
from jaxwarp.cli import main


def _audio_only(path):
    with av.open(str(path), "w") as c:
        s = c.add_stream("aac", rate=16000, layout="mono")
        for k in range(4):
            f = av.AudioFrame.from_ndarray(np.zeros((1, 1024), np.float32), format="fltp",
                                           layout="mono")
            f.sample_rate, f.pts, f.time_base = 16000, k * 1024, Fraction(1, 16000)
            for p in s.encode(f):
                c.mux(p)
        for p in s.encode(None):
            c.mux(p)
    return str(path)


def test_missing_unreadable_and_videoless_inputs_are_lines_of_the_report(pool, tmp_path):  # noqa: F811
    gone = str(tmp_path / "gone.mp4")
    bad = broken_clip(tmp_path / "bad.mp4")
    song = _audio_only(tmp_path / "song.mp4")
    out = tmp_path / "out"
    assert batch([gone, bad, song, "--out-dir", str(out)] + SMALL, pool) == 1
    rows = {r["input"]: r for r in json.loads((out / "report.json").read_text())["rows"]}
    assert [rows[p]["status"] for p in (gone, bad, song)] == ["failed"] * 3
    assert rows[gone]["error"] == f"cannot read {gone}: no such file"
    assert rows[bad]["error"].startswith(f"cannot read {bad}: ")
    assert rows[song]["error"] == f"{song} has no video stream"
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "report.csv",
                                                     "report.json"]


def test_an_output_folder_that_cannot_be_written_is_an_error_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    t0 = time.monotonic()
    assert main(["batch", str(tmp_path / "x.mp4"), "--out-dir", str(blocker / "out")]
                + SMALL) == 1
    assert time.monotonic() - t0 < 5  # no worker was started
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"jaxwarp: error: cannot write to the output folder {blocker / 'out'}")
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize("address", ["127.0.0.1:1", "192.0.2.1:6379"])
def test_an_unreachable_ray_address_is_an_error_that_names_it(tmp_path, capsys, address):
    pytest.importorskip("ray")
    clip = tmp_path / "x.mp4"
    clip.write_bytes(b"x")
    t0 = time.monotonic()
    assert main(["batch", str(clip), "--out-dir", str(tmp_path / "out"), "--ray", address]
                + SMALL) == 1
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"jaxwarp: error: cannot reach the Ray cluster at {address}: ")
    assert len(err.splitlines()) == 1
