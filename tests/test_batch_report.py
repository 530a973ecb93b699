"""The batch report: the face displacement it quotes (worked out by hand on a 2 x 2 mesh) and
report.json / report.csv with one row per video."""

import csv
import json

import numpy as np

from jaxwarp.batch import COLUMNS, write_report
from jaxwarp.batch._tally import face_displacement
from jaxwarp.projection import uniform_grid


def test_face_displacement_of_a_constant_shift_is_its_length():
    grid = uniform_grid(10, 10, 2, 2)
    total, count = face_displacement(grid + np.array([3.0, 4.0]), grid, [(0, 2.0, 2.0, 6.0, 8.0)])
    assert count == 25 and total / count == 5.0


def test_face_displacement_is_bilinear_between_vertices():
    # x displacement 0 at x = 0 and 2 at x = 10: 0.2 x; the box's 5 x 5 samples sit at
    # x = 1, 3, 5, 7, 9 (cells centred in the box), mean 0.2 * 5 = 1.
    grid = uniform_grid(10, 10, 2, 2)
    mesh = grid.copy()
    mesh[:, 1, 0] += 2.0
    total, count = face_displacement(mesh, grid, [(7, 0.0, 0.0, 10.0, 10.0)])
    assert np.isclose(total / count, 1.0)
    two = face_displacement(mesh, grid, [(7, 0.0, 0.0, 10.0, 10.0), (8, 0.0, 0.0, 5.0, 5.0)])
    assert two[1] == 50 and np.isclose(two[0], total + 25 * 0.5)  # second box: x = 0.5 .. 4.5
    assert face_displacement(mesh, grid, []) == (0.0, 0)


def test_report_json_and_csv_hold_one_row_per_video(tmp_path):
    rows = [
        {"input": "/v/a.mp4", "output": "/o/a.mp4", "status": "done", "frames_in": 8,
         "frames_out": 8, "video_fps": 24.0, "fps": 3.25, "wall_s": 2.4615, "faces_seen": 1,
         "face_displacement_px": 0.2126, "segments": 1, "worker": "local/0", "engine": "local",
         "warnings": []},
        {"input": "/v/b.mp4", "output": "/o/b.mp4", "status": "failed",
         "error": "cannot read /v/b.mp4: moov atom not found", "engine": "local"},
        {"input": "/v/c.mp4", "output": "/o/c.mp4", "status": "skipped", "reason": "done before"},
    ]
    pj, pc = write_report(str(tmp_path), rows, {"engine": "local", "workers": 2})
    rep = json.loads(open(pj).read())
    assert rep["engine"] == "local" and rep["workers"] == 2
    assert rep["videos"] == {"done": 1, "skipped": 1, "failed": 1, "interrupted": 0}
    assert [r["status"] for r in rep["rows"]] == ["done", "failed", "skipped"]
    assert set(rep["rows"][0]) == set(COLUMNS)
    with open(pc, newline="") as fh:
        table = list(csv.DictReader(fh))
    assert list(table[0]) == list(COLUMNS)
    assert table[0]["fps"] == "3.25" and table[0]["face_displacement_px"] == "0.2126"
    assert table[1]["error"] == "cannot read /v/b.mp4: moov atom not found"
    assert table[1]["frames_out"] == "" and table[2]["reason"] == "done before"
