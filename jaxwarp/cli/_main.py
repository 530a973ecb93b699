"""`main`: parse, run one command, turn every failure into a one-line error and an exit status."""

from __future__ import annotations

import importlib
import os
import sys
import warnings
from typing import Sequence

from ._common import EXIT_ERROR, EXIT_USAGE, CLIError
from ._parser import build_parser

__all__ = ["main"]

# command -> (module, function); a command's module (and the core it needs) loads when it runs
_COMMANDS = {"correct": ("._correct", "cmd_correct"), "demo": ("._demo", "cmd_demo"),
             "info": ("._info", "cmd_info"), "batch": ("..batch._command", "cmd_batch")}


def _error(msg: str) -> int:
    print(f"jaxwarp: error: {' '.join(msg.split())}", file=sys.stderr)
    return EXIT_ERROR


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Our warnings as one line in the command line's words; others as Python shows them."""
    text = str(message)
    if text.startswith("jaxwarp: ") or category.__module__.startswith("jaxwarp"):
        text = text.removeprefix("jaxwarp: ")
        print(f"jaxwarp: warning: {' '.join(text.split())}", file=file or sys.stderr)
    else:
        _default_show(message, category, filename, lineno, file, line)


_default_show = warnings.showwarning


def main(argv: Sequence[str] | None = None) -> int:
    """Run `jaxwarp ARGS` (`argv`; default: the process's arguments); returns the exit status:
    0, 1 (an error, one line on stderr), 2 (usage), 130 (SIGINT) or 143 (SIGTERM).

    Run as the program (`argv` None), an interrupted run ends the process right away once its
    partial output is removed (see `jaxwarp.cli._signals`)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    if getattr(args, "set", None) is not None:
        args.set = dict(args.set)
    from .. import video as V
    from ._signals import DeferredSignals, Interrupted

    warnings.showwarning = _show_warning
    try:
        module, name = _COMMANDS[args.command]
        run = getattr(importlib.import_module(module, __package__), name)
        with DeferredSignals(restore=argv is not None):
            return int(run(args) or 0)  # a signal after the output is complete changes nothing
    except KeyboardInterrupt as exc:
        code = exc.code if isinstance(exc, Interrupted) else 130
        what = "terminated" if code == 143 else "interrupted"
        print(f"jaxwarp: {what}; no output written", file=sys.stderr, flush=True)
        if argv is None:
            sys.stdout.flush()
            os._exit(code)  # no interpreter shutdown under threads that a signal cut short
        return code
    except (CLIError, V.VideoError) as exc:
        return _error(str(exc))
    except BrokenPipeError:
        return EXIT_ERROR
    except OSError as exc:  # a file or folder the system refused: say which, in one line
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return _error(f"{where}{exc.strerror or exc}")
    finally:
        warnings.showwarning = _default_show
