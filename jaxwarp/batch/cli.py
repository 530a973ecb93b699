"""`jaxwarp batch INPUTS... --out-dir DIR`: the command line of the batch engine.

It takes the correction flags of `jaxwarp correct` (the same definitions,
`jaxwarp.cli.add_correction_flags`), plus the engine's: `--workers`, `--ray [ADDRESS]`,
`--split`, `--redo`, `--save-meshes`.
"""

from __future__ import annotations

import argparse
import os

__all__ = ["add_parser", "run"]

_BATCH_KEYS = ("inputs", "out_dir", "workers", "ray", "pin", "split", "split_warmup",
               "redo", "save_meshes", "func", "command")


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the `batch` subcommand to `jaxwarp`'s subparsers."""
    from ..cli import add_correction_flags

    b = sub.add_parser(
        "batch", help="correct many videos, on this machine or on a Ray cluster",
        description="Correct many videos with the settings of `jaxwarp correct`. Outputs mirror "
        "the inputs' names under DIR; DIR/manifest.json makes a rerun skip what is done and "
        "redo what changed or failed; DIR/report.json and report.csv say per video what was "
        "done. The exit status is 1 if any video failed.")
    b.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="video files, folders (searched for videos), glob patterns (quoted) or "
                        "CSV manifests (columns: input, and any of output, fov, focal_px, "
                        "focal_35mm, mode)")
    b.add_argument("--out-dir", required=True, metavar="DIR",
                   help="where the outputs, the manifest and the report go")
    e = b.add_argument_group("engine")
    e.add_argument("--workers", type=int, metavar="N",
                   help="workers (default: one per core; with --ray, one per GPU of the "
                        "cluster, else one per CPU)")
    e.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="run on Ray (pip install \"jaxwarp[cluster]\"): alone, a local Ray "
                        "instance; ADDRESS (HOST:PORT, ray://HOST:PORT or auto) joins a "
                        "running cluster")
    e.add_argument("--pin", action="store_true",
                   help="give each worker its own cores (its thread pools then fit them); "
                        "on a machine that also runs other work, leave it off so that the "
                        "system can move workers to idle cores")
    e.add_argument("--split", type=int, default=0, metavar="FRAMES",
                   help="share a video longer than 1.5 x FRAMES among workers in segments of "
                        "about FRAMES frames (default 0: one worker per video)")
    e.add_argument("--split-warmup", type=int, default=128, metavar="FRAMES",
                   help="frames each segment also solves before its first one, so that the "
                        "joined meshes match one worker's (default 128)")
    r = b.add_argument_group("batch")
    r.add_argument("--redo", action="store_true",
                   help="correct every input again, whatever the manifest says")
    r.add_argument("--save-meshes", action="store_true",
                   help="also write each output's meshes to OUTPUT.meshes.npy (float32, "
                        "frames x rows x cols x 2)")
    add_correction_flags(b)
    b.set_defaults(func=run)
    return b


def default_cache_dir() -> str:
    """JAX's persistent compile cache for the workers: $JAX_COMPILATION_CACHE_DIR if set, else
    $XDG_CACHE_HOME/jaxwarp/jax (~/.cache/jaxwarp/jax)."""
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return os.environ["JAX_COMPILATION_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxwarp", "jax")


def _check(args, CLIError) -> None:
    if not (0.0 <= args.strength <= 1.0):
        raise CLIError(f"--strength must be in [0, 1], got {args.strength:g}")
    if args.past < 0 or args.lookahead < 0:
        raise CLIError("--past and --lookahead must be >= 0")
    if args.stride != 1:
        from ..solve import check_stride

        try:
            check_stride(args.stride, args.mode, args.lookahead)
        except ValueError as exc:
            raise CLIError(f"--stride: {exc} (--mode {args.mode})") from exc
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"--workers must be >= 1, got {args.workers}")
    if args.split < 0 or args.split_warmup < 0:
        raise CLIError("--split and --split-warmup must be >= 0")
    if args.debug:
        raise CLIError("--debug writes overlays for one video; run `jaxwarp correct IN OUT "
                       "--debug DIR` on the video you want to look at")
    if args.side_by_side:
        raise CLIError("in a batch, --side-by-side takes no PATH: each video's goes beside its "
                       "output as NAME_side_by_side.EXT")
    if args.side_by_side is not None and args.split:
        raise CLIError("--side-by-side cannot be combined with --split")


def run(args) -> int:
    """Run `jaxwarp batch`; returns the exit status."""
    from ..cli import CLIError
    from ._jobs import BatchError, collect_jobs
    from ._run import BatchConfig, run_batch

    _check(args, CLIError)
    options = {k: v for k, v in vars(args).items() if k not in _BATCH_KEYS}
    if isinstance(options.get("set"), list):
        options["set"] = dict(options["set"])
    cfg = BatchConfig(out_dir=args.out_dir, engine="ray" if args.ray else "local",
                      workers=args.workers,
                      ray_address=None if args.ray in (None, "local") else args.ray,
                      redo=args.redo, split=args.split, warmup=args.split_warmup,
                      save_meshes=args.save_meshes, cache_dir=default_cache_dir(),
                      quiet=args.quiet, pin=args.pin)
    try:
        jobs = collect_jobs(args.inputs, args.out_dir)
        return run_batch(jobs, options, cfg)
    except BatchError as exc:
        raise CLIError(str(exc)) from None
