"""Helpers shared by the benchmark scripts."""

from __future__ import annotations

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def git_commit() -> str:
    """The repository's HEAD commit (short), with "+dirty" when jaxwarp/ has local changes."""
    import subprocess as sp

    try:
        head = sp.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                      text=True).stdout.strip()
        dirty = sp.run(["git", "status", "--porcelain", "--", "jaxwarp"], cwd=ROOT,
                       capture_output=True, text=True).stdout.strip()
        return (head or "unknown") + ("+dirty" if dirty else "")
    except OSError:
        return "unknown"
