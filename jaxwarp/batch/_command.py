"""`jaxwarp batch INPUTS... --out-dir DIR`: the command (its arguments are defined in
`jaxwarp.cli._parser`, which gives `correct` and `batch` the same correction flags)."""

from __future__ import annotations

__all__ = ["cmd_batch", "BATCH_KEYS"]

# the arguments that are the batch's own, not a correction setting
BATCH_KEYS = ("inputs", "out_dir", "workers", "ray", "pin", "split", "split_warmup", "redo",
              "save_meshes", "command")


def _check(args) -> None:
    """The batch's own options (the correction flags are `correct`'s checks)."""
    from ..cli import CLIError
    from ..cli._correct import check_options

    check_options(args)
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"--workers must be >= 1, got {args.workers}")
    if args.split < 0 or (args.split_warmup is not None and args.split_warmup < 0):
        raise CLIError("--split and --split-warmup must be >= 0")
    if args.side_by_side is not None and args.split:
        raise CLIError("--side-by-side cannot be combined with --split")


def cmd_batch(args, *, pool=None) -> int:
    """Run `jaxwarp batch`; returns the exit status. `pool`: a running pool to use (and leave
    running) instead of starting one."""
    from ..cli import CLIError
    from ._jobs import BatchError, collect_jobs
    from ._run import BatchConfig, run_batch

    _check(args)
    options = {k: v for k, v in vars(args).items() if k not in BATCH_KEYS}
    if isinstance(options.get("set"), list):  # `main` makes it a dict; a caller may not have
        options["set"] = dict(options["set"])
    cfg = BatchConfig(out_dir=args.out_dir, engine="ray" if args.ray else "local",
                      workers=args.workers,
                      ray_address=None if args.ray in (None, "local") else args.ray,
                      redo=args.redo, split=args.split, warmup=args.split_warmup,
                      save_meshes=args.save_meshes, quiet=args.quiet, pin=args.pin)
    try:
        jobs = collect_jobs(args.inputs, args.out_dir)
        return run_batch(jobs, options, cfg, pool=pool)
    except BatchError as exc:
        raise CLIError(str(exc)) from None
