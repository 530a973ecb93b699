"""`jaxwarp batch INPUTS... --out-dir DIR`: the command (its arguments are in
`jaxwarp.cli._parser`, shared with `jaxwarp correct`)."""

from __future__ import annotations

__all__ = ["cmd_batch"]

# the arguments that are the batch's own, not a correction setting
BATCH_KEYS = ("inputs", "out_dir", "workers", "ray", "pin", "split", "split_warmup", "redo",
              "save_meshes", "command")


def cmd_batch(args, *, pool=None) -> int:
    """Run `jaxwarp batch`; returns the exit status. `pool`: a running pool to use (and leave
    running) instead of starting one."""
    raise NotImplementedError("rewritten on the Corrector in the next commit")
