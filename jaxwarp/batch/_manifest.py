"""The batch manifest, `DIR/manifest.json`: per output, the input's content hash, the settings
and the result, so that a rerun skips what is done and redoes what changed or failed.

Every finished video is appended at once to `DIR/manifest.log` (one JSON line, flushed to
disk), so an interrupted or killed batch keeps everything it finished, and the cost of a record
does not grow with the size of the library. Loading replays the log over the snapshot
(`manifest.json`; a torn last line is ignored); `compact()`, at the start and the end of a
batch, writes the snapshot (to a temporary name, then renamed) and empties the log.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

from ._files import atomic_file
from ._jobs import Job, content_hash

__all__ = ["Manifest", "Decision", "MANIFEST_NAME"]

MANIFEST_NAME = "manifest.json"
LOG_NAME = "manifest.log"
_FORMAT = "jaxwarp-batch-manifest"


@dataclass(frozen=True)
class Decision:
    """Whether a job runs, and why: `reason` is new, changed, settings changed, failed before,
    output missing, redo (asked for) or done (skipped)."""

    run: bool
    reason: str
    sha256: str | None = None


def write_json_atomic(path: str, obj) -> None:
    """Write JSON to `path` atomically (`atomic_file`)."""
    with atomic_file(path) as fh:
        json.dump(obj, fh, indent=1, sort_keys=True, default=str)
        fh.write("\n")


class Manifest:
    """Entries keyed by the job's key (its output path relative to DIR)."""

    def __init__(self, out_dir: str):
        self.path = os.path.join(out_dir, MANIFEST_NAME)
        self.log = os.path.join(out_dir, LOG_NAME)
        self.entries: dict[str, dict] = {}
        if os.path.exists(self.path):
            try:
                with open(self.path) as fh:
                    data = json.load(fh)
            except (OSError, ValueError) as exc:
                raise ValueError(f"cannot read the batch manifest {self.path}: {exc}; move it "
                                 f"away to start the batch afresh") from exc
            if not isinstance(data, dict) or data.get("format") != _FORMAT:
                raise ValueError(f"{self.path} is not a jaxwarp batch manifest; choose another "
                                 f"--out-dir or move the file away")
            self.entries = dict(data.get("entries") or {})
        try:
            with open(self.log) as fh:
                for line in fh:
                    try:
                        rec = json.loads(line)
                    except ValueError:  # the last line of a killed batch, half written
                        continue
                    if isinstance(rec, dict) and "key" in rec and "entry" in rec:
                        self.entries[rec["key"]] = rec["entry"]
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise ValueError(f"cannot read the batch log {self.log}: {exc}") from exc

    def _hash(self, job: Job) -> str:
        """The input's sha256, reused from the manifest while its size and mtime are unchanged."""
        st = os.stat(job.input)
        e = self.entries.get(job.key) or {}
        if (e.get("input") == job.input and e.get("size") == st.st_size
                and e.get("mtime_ns") == st.st_mtime_ns and e.get("sha256")):
            return e["sha256"]
        return content_hash(job.input)

    def decide(self, job: Job, settings_digest: str, *, redo: bool = False,
               also_needed: tuple[str, ...] = ()) -> Decision:
        """Whether `job` must run. Raises OSError when its input cannot be read."""
        digest = self._hash(job)
        e = self.entries.get(job.key)
        if redo:
            return Decision(True, "redo", digest)
        if e is None:
            return Decision(True, "new", digest)
        if e.get("status") != "done":
            return Decision(True, "failed before", digest)
        if e.get("sha256") != digest:
            return Decision(True, "changed", digest)
        if e.get("settings_hash") != settings_digest:
            return Decision(True, "settings changed", digest)
        for p in (job.output, *also_needed):
            if not os.path.exists(p):
                return Decision(True, "output missing", digest)
        return Decision(False, "done", digest)

    def record(self, job: Job, sha256: str | None, settings: dict, settings_digest: str,
               result: dict) -> None:
        """Store a finished (done or failed) job and rewrite the file."""
        try:
            st = os.stat(job.input)
            size, mtime = st.st_size, st.st_mtime_ns
        except OSError:
            size = mtime = None
        entry = {
            "input": job.input, "output": job.output, "size": size, "mtime_ns": mtime,
            "sha256": sha256, "settings": settings, "settings_hash": settings_digest,
            "status": result.get("status"), "error": result.get("error"), "result": result,
        }
        self.entries[job.key] = entry
        line = json.dumps({"key": job.key, "entry": entry}, sort_keys=True, default=str)
        with open(self.log, "a") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def result_of(self, key: str) -> dict | None:
        e = self.entries.get(key)
        return None if e is None else e.get("result")

    def compact(self) -> None:
        """Write the snapshot and empty the log."""
        write_json_atomic(self.path, {"format": _FORMAT, "version": 1, "entries": self.entries})
        try:
            os.remove(self.log)
        except FileNotFoundError:
            pass
