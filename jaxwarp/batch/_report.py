"""The batch report: `DIR/report.json` (the run and a row per video) and `DIR/report.csv` (the
rows, for a spreadsheet).

Columns: input, output, status (done, skipped: done before with the same input and settings,
failed, interrupted), reason (why it ran), error, frames_in (decoded), frames_out (written),
video_fps (the clip's frame rate), fps (frames written per second of wall time), wall_s,
faces_seen (face tracks), face_displacement_px (the mean length of the mesh's displacement
sampled over the face boxes: how much the faces were corrected), segments (workers that shared
the video), worker, engine, warnings.
"""

from __future__ import annotations

import csv
import os

from ._files import atomic_file
from ._manifest import write_json_atomic

__all__ = ["COLUMNS", "write_report", "REPORT_JSON", "REPORT_CSV"]

REPORT_JSON = "report.json"
REPORT_CSV = "report.csv"
COLUMNS = ("input", "output", "status", "reason", "error", "frames_in", "frames_out",
           "video_fps", "fps", "wall_s", "faces_seen", "face_displacement_px", "segments",
           "worker", "engine", "warnings")


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "; ".join(str(x) for x in v)
    return str(v)


def write_report(out_dir: str, rows: list[dict], summary: dict) -> tuple[str, str]:
    """Write report.json and report.csv atomically; returns their paths."""
    rows = [{c: r.get(c) for c in COLUMNS} for r in rows]
    counts = {s: sum(r["status"] == s for r in rows)
              for s in ("done", "skipped", "failed", "interrupted")}
    pj = os.path.join(out_dir, REPORT_JSON)
    write_json_atomic(pj, {**summary, "videos": counts, "rows": rows})
    pc = os.path.join(out_dir, REPORT_CSV)
    with atomic_file(pc, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([_cell(r[c]) for c in COLUMNS])
    return pj, pc
