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


def cpu_model() -> str:
    """The CPU's model name and its widest vector units (timings differ between hosts that a
    machine type does not tell apart: compare within one run)."""
    import platform

    name, flags = platform.processor() or platform.machine(), set()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name") and ":" in line:
                    name = line.split(":", 1)[1].strip()
                elif line.startswith("flags") and ":" in line:
                    flags = set(line.split(":", 1)[1].split())
                if flags and name:
                    break
    except OSError:
        pass
    vec = [f for f in ("avx512f", "avx2", "avx", "neon", "asimd") if f in flags]
    return f"{name} ({vec[0]})" if vec else name
