"""What every command shares: the user-facing error, messages on stderr, the mode names."""

from __future__ import annotations

import sys

__all__ = ["CLIError", "say", "MODES", "EXIT_ERROR", "EXIT_USAGE"]

# The solver's modes (`jaxwarp.solve.MODES`, which imports JAX; a test keeps the two equal).
MODES = ("full", "window", "sequential", "per_frame")
EXIT_ERROR = 1
EXIT_USAGE = 2


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 1."""


def say(args, msg: str) -> None:
    """A message on stderr, unless --quiet."""
    if not getattr(args, "quiet", False):
        print(f"jaxwarp: {msg}", file=sys.stderr, flush=True)
