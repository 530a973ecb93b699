"""Output files written atomically: a hidden partial file beside the output, renamed onto it.

A writer (`VideoWriter`, `write_image`) writes into `partial_path(output)`, a new file
`.NAME.partial-PID-HOST-TOKEN.EXT` in the output's folder, and renames it onto the output only
once the file is complete. So an interrupted or failed run never leaves a file that looks finished,
and an existing output is replaced in one step or not at all.

- **Permissions.** The partial is created like any new file (mode 0666 less the process's umask),
  so the output gets the permissions the umask gives, also where it replaces an existing file.
- **Stale partials.** A run that is killed outright (SIGKILL, a crash, a power cut) cannot remove
  its partial. The name holds the writing process's id and host, so a later writer of the same
  output removes the partials whose process is gone. Partials of a live process, or of another
  host (a shared folder), are left alone.
"""

from __future__ import annotations

import errno
import os
import re
import secrets
import socket

from ._common import VideoError, _one_line

__all__ = ["partial_path", "stale_partials", "remove_stale_partials"]


def _host_tag() -> str:
    tag = re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname().split(".")[0])[:32]
    return tag or "host"


_HOST = _host_tag()


def _split(path: str) -> tuple[str, str, str]:
    folder, name = os.path.split(os.path.abspath(os.fspath(path)))
    stem, ext = os.path.splitext(name)
    return folder, stem, ext


def _pattern(stem: str, ext: str) -> re.Pattern:
    return re.compile(re.escape(f".{stem}.partial-") + r"(\d+)-([A-Za-z0-9_]+)-[0-9a-f]{8}"
                      + re.escape(ext) + "$")


def _pid_alive(pid: int) -> bool:
    """Whether process `pid` exists on this machine (a process of another user counts)."""
    if pid <= 0:
        return True  # not a pid we wrote: leave the file alone
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists and belongs to someone else
        return True
    return True


def stale_partials(path: str) -> list[str]:
    """Partial files of `path` left by processes of this host that no longer run."""
    folder, stem, ext = _split(path)
    if os.name == "nt":  # os.kill(pid, 0) would end the process there
        return []
    rx = _pattern(stem, ext)
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    found = []
    for name in names:
        m = rx.match(name)
        if m is None or m.group(2) != _HOST:
            continue
        pid = int(m.group(1))
        if pid != os.getpid() and not _pid_alive(pid):
            found.append(os.path.join(folder, name))
    return sorted(found)


def remove_stale_partials(path: str) -> list[str]:
    """Remove the partial files of `path` whose process is gone (see the module doc); returns
    the paths removed."""
    removed = []
    for p in stale_partials(path):
        try:
            os.remove(p)
            removed.append(p)
        except OSError:
            pass
    return removed


def check_output(path: str) -> str:
    """The absolute folder of output `path`, after checking that a file can go there."""
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise VideoError(f"cannot write {path}: folder {folder} does not exist")
    if os.path.isdir(path):
        raise VideoError(f"cannot write {path}: it is a folder")
    return folder


def partial_path(path: str) -> str:
    """Create the partial file for output `path` and return its name (see the module doc).

    It starts with a dot and keeps the extension (so the muxer is chosen from it) but does not end
    in the output's name, so it never looks like the finished file. Stale partials of the same
    output are removed first. Raises `VideoError` naming the output when the file cannot be made.
    """
    folder = check_output(path)
    _, stem, ext = _split(path)
    remove_stale_partials(path)
    for _ in range(100):
        tmp = os.path.join(folder, f".{stem}.partial-{os.getpid()}-{_HOST}-"
                                   f"{secrets.token_hex(4)}{ext}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise VideoError(f"cannot write {path}: cannot create a file in {folder} "
                             f"({_one_line(exc)})") from exc
        os.close(fd)
        return tmp
    raise VideoError(f"cannot write {path}: no free name for its partial file in {folder}")


def commit_partial(tmp: str, path: str) -> None:
    """Rename the finished partial `tmp` onto `path`; on failure remove it and raise `VideoError`."""
    try:
        os.replace(tmp, path)
    except OSError as exc:
        discard_partial(tmp)
        reason = "it is a folder" if exc.errno == errno.EISDIR else _one_line(exc)
        raise VideoError(f"cannot write {path}: {reason}") from exc


def discard_partial(tmp: str | None) -> None:
    """Remove a partial file, quietly (it may be gone already)."""
    if tmp is None:
        return
    try:
        os.remove(tmp)
    except OSError:
        pass
