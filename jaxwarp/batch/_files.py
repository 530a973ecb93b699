"""The batch's own files (manifest, report, meshes, records) written atomically, the way
`jaxwarp.video` writes its outputs: into a hidden partial file beside them (which a later run
removes if this process is killed), renamed onto the file when complete, with the permissions
the umask gives."""

from __future__ import annotations

import contextlib
from typing import IO, Iterator

__all__ = ["atomic_file"]


@contextlib.contextmanager
def atomic_file(path: str, mode: str = "w", **kw) -> Iterator[IO]:
    """`with atomic_file(path) as fh:` writes `path` whole or not at all."""
    from .. import video as V
    from ..video._outputs import commit_partial, discard_partial

    tmp = V.partial_path(path)
    try:
        with open(tmp, mode, **kw) as fh:
            yield fh
        commit_partial(tmp, path)
    except BaseException:
        discard_partial(tmp)
        raise
