"""The job model of `jaxwarp batch`: which videos, where their outputs go, with which settings.

INPUTS are files, folders (searched recursively for videos), glob patterns (their videos), or
CSV manifests
with a row per video and per-file focal, FOV and mode. Output names mirror the inputs: a file
goes to `DIR/NAME`, a folder's videos to `DIR/` plus their path inside the folder, a glob's
matches to `DIR/` plus their path below the pattern's fixed part, a CSV row to its `output`
column (relative to DIR) or else to `DIR/NAME`.

An input that cannot be a job (a missing file, a glob that matches nothing, a bad CSV value) is
kept as a `Job` with its `error` set, so that it becomes one line of the report.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import json
import os
from dataclasses import dataclass, field

__all__ = ["Job", "BatchError", "collect_jobs", "content_hash", "job_settings",
           "settings_hash", "SETTINGS", "CSV_COLUMNS"]

VIDEO_EXTENSIONS = (".mp4", ".mov", ".m4v", ".mkv", ".avi", ".webm")  # as jaxwarp.video

# The `correct` flags that change an output (and so, when changed, make a video be redone).
SETTINGS = ("method", "mode", "past", "lookahead", "stride", "preset", "set", "strength", "fit",
            "pannini_d", "zorin_barr_lambda", "fir_taps", "undistort", "fisheye",
            "undistort_balance", "fov", "focal_px", "focal_35mm", "focal_file",
            "focal_file_unit", "sensor_width_mm", "side_by_side", "codec", "crf", "x264_preset",
            "no_audio", "backfill")
# Per-file columns of a CSV manifest besides `input` and `output`.
CSV_COLUMNS = ("fov", "focal_px", "focal_35mm", "mode")
_MODES = ("full", "window", "sequential", "per_frame")


class BatchError(Exception):
    """A problem with the batch as a whole (not one video): printed as one line, exit status 1."""


@dataclass(frozen=True)
class Job:
    """One input video of a batch.

    Attributes:
        key: the output's path relative to DIR (posix); unique in a batch; the manifest's key.
        input, output: absolute paths.
        overrides: per-file settings from a CSV manifest (fov, focal_px, focal_35mm, mode).
        error: why this input cannot run (missing file, bad manifest row), or None.
    """

    key: str
    input: str
    output: str
    overrides: dict = field(default_factory=dict)
    error: str | None = None


def _is_glob(text: str) -> bool:
    return glob.has_magic(text)


def _videos_under(folder: str) -> list[str]:
    found = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for f in sorted(files):
            if not f.startswith(".") and os.path.splitext(f)[1].lower() in VIDEO_EXTENSIONS:
                found.append(os.path.join(root, f))
    return sorted(found)


def _glob_base(pattern: str) -> str:
    """The folder part of a pattern before its first wildcard."""
    parts = pattern.replace(os.sep, "/").split("/")
    fixed = []
    for p in parts:
        if glob.has_magic(p):
            break
        fixed.append(p)
    return "/".join(fixed) or "."


def _key(rel: str) -> str:
    return os.path.normpath(rel).replace(os.sep, "/")


def _parse_row_value(name: str, text: str):
    text = text.strip()
    if not text:
        return None
    if name == "mode":
        if text not in _MODES:
            raise ValueError(f"mode must be one of {', '.join(_MODES)}, got {text!r}")
        return text
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{name} is not a number: {text!r}") from None
    if not (v > 0 and v < float("inf")):
        raise ValueError(f"{name} must be positive, got {text!r}")
    return v


def _read_csv(path: str, out_dir: str) -> list[Job]:
    """Jobs from a CSV manifest: a header row with `input` and any of `output`, fov, focal_px,
    focal_35mm, mode. Relative input paths are relative to the CSV's folder."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
            header = rows[0].keys() if rows else []
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise BatchError(f"cannot read manifest {path}: {exc}") from exc
    if not rows:
        raise BatchError(f"manifest {path} has no rows (a header with an `input` column, then "
                         f"one row per video)")
    cols = {c.strip() for c in header if c is not None}
    if "input" not in cols:
        raise BatchError(f"manifest {path} has no `input` column (columns: {sorted(cols)})")
    unknown = cols - {"input", "output", *CSV_COLUMNS}
    if unknown:
        raise BatchError(f"manifest {path}: unknown column(s) {sorted(unknown)}; known: input, "
                         f"output, {', '.join(CSV_COLUMNS)}")
    base = os.path.dirname(os.path.abspath(path))
    jobs = []
    for line, raw in enumerate(rows, 2):
        row = {(k or "").strip(): (v or "") for k, v in raw.items()}
        src = row["input"].strip()
        if not src:
            continue
        inp = os.path.normpath(os.path.join(base, os.path.expanduser(src)))
        rel = row.get("output", "").strip() or os.path.basename(inp)
        key = _key(rel)
        error = None
        overrides = {}
        for name in CSV_COLUMNS:
            try:
                v = _parse_row_value(name, row.get(name, ""))
            except ValueError as exc:
                error = f"manifest {os.path.basename(path)} line {line}: {exc}"
                break
            if v is not None:
                overrides[name] = v
        given = [n for n in ("fov", "focal_px", "focal_35mm") if n in overrides]
        if error is None and len(given) > 1:
            error = (f"manifest {os.path.basename(path)} line {line}: give the focal one way "
                     f"only (fov, focal_px or focal_35mm), got {', '.join(given)}")
        if key.startswith("../") or os.path.isabs(rel):
            error = f"manifest {os.path.basename(path)} line {line}: output {rel!r} is not inside DIR"
        jobs.append(Job(key, inp, os.path.join(out_dir, key), overrides, error))
    return jobs


def collect_jobs(inputs: list[str], out_dir: str) -> list[Job]:
    """The jobs of a batch, in the order given (a folder's or glob's videos sorted by path).

    Raises `BatchError` for a problem that concerns the whole batch: two inputs with the same
    output, a CSV manifest that cannot be read.
    """
    out_dir = os.path.abspath(out_dir)
    jobs: list[Job] = []
    for spec in inputs:
        if spec.lower().endswith(".csv") and os.path.isfile(spec):
            jobs.extend(_read_csv(spec, out_dir))
        elif os.path.isdir(spec):
            found = _videos_under(spec)
            if not found:
                jobs.append(Job(_key(os.path.basename(os.path.abspath(spec))),
                                os.path.abspath(spec), "", {},
                                f"folder {spec} holds no videos ({', '.join(VIDEO_EXTENSIONS)})"))
            for f in found:
                key = _key(os.path.relpath(f, spec))
                jobs.append(Job(key, os.path.abspath(f), os.path.join(out_dir, key)))
        elif _is_glob(spec):
            found = sorted(f for f in glob.glob(spec, recursive=True) if os.path.isfile(f)
                           and os.path.splitext(f)[1].lower() in VIDEO_EXTENSIONS)
            if not found:
                jobs.append(Job(_key(spec), spec, "", {}, f"{spec} matches no video"))
            base = _glob_base(spec)
            for f in found:
                key = _key(os.path.relpath(f, base))
                jobs.append(Job(key, os.path.abspath(f), os.path.join(out_dir, key)))
        else:
            key = _key(os.path.basename(spec))
            err = None
            if not os.path.exists(spec):
                err = f"cannot read {spec}: no such file"
            jobs.append(Job(key, os.path.abspath(spec), os.path.join(out_dir, key), {}, err))
    seen: dict[str, Job] = {}
    for j in jobs:
        if j.error is not None and not j.output:
            continue
        if j.key in seen:
            raise BatchError(f"two inputs would be written to the same output {j.key}: "
                             f"{seen[j.key].input} and {j.input}; rename one or use a CSV "
                             f"manifest with an output column")
        seen[j.key] = j
        if j.error is None and os.path.abspath(j.input) == os.path.abspath(j.output):
            raise BatchError(f"the output of {j.input} is the input itself; choose another "
                             f"--out-dir")
    return jobs


def content_hash(path: str, chunk: int = 1 << 20) -> str:
    """sha256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            b = fh.read(chunk)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


def _file_digest(path) -> str | None:
    if not path:
        return None
    try:
        return content_hash(path)
    except OSError:
        return None


def job_settings(options: dict, job: Job, extra: dict | None = None) -> dict:
    """The settings that make an output what it is: the `correct` flags (with the job's CSV
    overrides), the contents of the calibration and focal files, the jaxwarp version and
    `extra` (the batch's own: segment split, meshes)."""
    from .. import __version__

    s = {k: options.get(k) for k in SETTINGS}
    if any(k in job.overrides for k in ("fov", "focal_px", "focal_35mm")):
        s.update(fov=None, focal_px=None, focal_35mm=None)
    s.update(job.overrides)
    if isinstance(s.get("set"), dict):
        s["set"] = dict(sorted(s["set"].items()))
    s["undistort_sha256"] = _file_digest(s.get("undistort"))
    s["focal_file_sha256"] = _file_digest(s.get("focal_file"))
    s["jaxwarp"] = __version__
    s.update(extra or {})
    return s


def settings_hash(settings: dict) -> str:
    """A short stable digest of `job_settings`."""
    text = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
