"""`jaxwarp correct IN OUT`: a video, an image sequence or a photo through one `Corrector`.

Videos are streamed. `--mode window`, `sequential` and `per_frame` make one pass holding about
past + lookahead frames. `--mode full` makes two: the first decodes and perceives, keeping a
compact record per frame; then the joint solve runs block by block, and each block's frames are
decoded again, rendered and written as it is solved, so memory stays flat in the video's length.
The stages run in parallel (`Corrector.run`): decoding, perception, the solve and encoding each
in a thread of its own, rendering on the main one; `--timings` says what each stage took.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
import warnings

from .. import video as V
from .._stages import Behind, StageClock
from ..pipeline import Corrector, FrameInput, Observer, Progress
from ..projection import fov_from_focal
from ..solve import check_stride
from ._common import CLIError, say
from ._focal import focal_from_args, focal_schedule
from ._io import Meta, Sink, check_paths, open_source
from ._signals import Checkpoints, check
from ._undistort import make_undistorter

__all__ = ["cmd_correct", "correct_one", "make_corrector", "check_options", "debug_every",
           "timings_line"]


def debug_every(n_frames: int | None, every: int | None) -> int:
    """The frames between two --debug overlays: --debug-every, else every 15th, and on a long
    video fewer, about 50 overlays in all."""
    if every is not None:
        return every
    return max(15, math.ceil((n_frames or 0) / 50))


def check_options(args) -> None:
    """The method options that need no file: checked before anything is read."""
    if not (0.0 <= args.strength <= 1.0):
        raise CLIError(f"--strength must be in [0, 1], got {args.strength:g}")
    if args.past < 0 or args.lookahead < 0:
        raise CLIError("--past and --lookahead must be >= 0")
    if getattr(args, "backfill", None) is not None and args.backfill < 0:
        raise CLIError(f"--backfill must be >= 0 frames, got {args.backfill}")
    if args.debug_every is not None and args.debug_every < 1:
        raise CLIError(f"--debug-every must be >= 1, got {args.debug_every}")
    try:
        check_stride(args.stride, args.mode, args.lookahead)
    except ValueError as exc:
        raise CLIError(f"--stride: {exc} (--mode {args.mode})") from exc


def make_corrector(args, *, mode: str | None = None, observers=(), keep_frames: bool = True,
                   n_frames: int | None = None):
    """The `Corrector` that the options ask for, or a one-line error."""
    check_options(args)
    mode = mode or args.mode
    try:
        return Corrector(
            args.preset, mode=mode, past=args.past, lookahead=args.lookahead,
            stride=args.stride if mode == args.mode else 1, method=args.method,
            strength=args.strength, fir_taps=args.fir_taps, fit=args.fit,
            pannini_d=args.pannini_d, zorin_barr_lambda=args.zorin_barr_lambda,
            keep_frames=keep_frames, observers=observers, n_frames=n_frames,
            backfill=getattr(args, "backfill", None), **(args.set or {}))
    except (TypeError, ValueError) as exc:
        raise CLIError(str(exc)) from exc


class _Announce(Observer):
    """Says what the run is doing where the progress bar does not show it."""

    def __init__(self, args):
        self.args = args

    def finishing(self, corrector) -> None:
        if corrector.needs_solve_first:
            say(self.args, f"solving {corrector.stats.frames_in} frames jointly (mode full) "
                           f"and rendering")


def cmd_correct(args) -> int:
    inp, out = args.input, args.output
    check_options(args)
    check_paths(inp, out)
    if V.is_image_path(inp) and os.path.isfile(inp):
        return _correct_photo(args)
    src = open_source(args)
    und = make_undistorter(args, src.width, src.height)
    focal_at, focal_desc = focal_schedule(args, src, und)
    say(args, f"{inp}: {src.width}x{src.height}, {src.n} frames at {float(src.fps):.3f} fps; "
              f"focal {focal_desc}; method {args.method}"
              + (f", mode {args.mode}" if args.method == "ours" else ""))
    observers = [Progress(src.n, disable=args.quiet), _Announce(args), Checkpoints()]
    debug = None
    if args.debug:
        from ..debug import DebugWriter

        debug = DebugWriter(args.debug, every=debug_every(src.n, args.debug_every),
                            fps=float(src.fps), method=args.method)
        observers.append(debug)
    corrector = make_corrector(args, observers=observers, keep_frames=False,
                               n_frames=src.n or None)
    t0 = time.perf_counter()
    try:
        sink, encode_s = correct_one(corrector, src, out, args, und, focal_at)
    finally:
        observers[0].close()
    st = corrector.stats
    if src.info is not None and st.frames_out != src.n:
        say(args, f"note: decoded {st.frames_out} frames, the container said {src.n}")
    solved = ""
    if corrector.config is not None:
        solved = (f"; {st.solves} solve{'s' * (st.solves != 1)}, largest estimated vertex error "
                  f"{st.max_error_px:.2g} px")
        if not st.converged:
            say(args, "warning: the solver did not fully converge")
    say(args, f"wrote {out} ({st.frames_out} frames{solved})"
              + (f" and {sink.sbs_path}" if sink.sbs else ""))
    if debug is not None:
        say(args, f"debug files in {args.debug}")
    if args.timings:
        print("jaxwarp: " + timings_line({**st.seconds, "encode": encode_s}, st.frames_out,
                                         time.perf_counter() - t0), file=sys.stderr)
    return 0


def correct_one(corrector, src, out: str, args, und, focal_at, *,
                threads: int | None = None) -> tuple[Sink, float]:
    """One video or image sequence through `corrector` into `out`: the loop of `jaxwarp
    correct`, shared with `jaxwarp batch` (whose workers keep one corrector from video to
    video). The output appears only when it is complete; on any failure or interruption the
    partial files are removed. `threads`: OpenCV's and onnxruntime's threads beside the solve
    (None: half this process's cores; a batch worker gives its share). The solver's
    non-convergence is left to the caller to say (`corrector.stats.converged`). Returns the
    sink and the seconds spent encoding."""
    sink = Sink(out, src, args)
    try:
        with warnings.catch_warnings():  # said once by the caller, in its own words
            warnings.filterwarnings("ignore", "jaxwarp: the mesh solve", RuntimeWarning)
            encode_s = _run(corrector, src, sink, und, focal_at, args.input, threads=threads)
        sink.close()
    except BaseException:
        sink.abort()
        raise
    return sink, encode_s


_ORDER = ("decode", "perception", "frame data", "solve", "frames again", "render", "encode")
_PERCEPTION = ("face detection", "face tracking", "segmentation", "lines")


def timings_line(seconds: dict, frames: int, wall_s: float) -> str:
    """One line: each stage's ms per frame (`seconds` per stage, as `CorrectorStats.seconds`
    gives them) and the run's ms per frame and frames per second."""
    n = max(frames, 1)
    ms = {k: 1e3 * v / n for k, v in seconds.items()}
    parts = []
    for k in _ORDER:
        if k not in ms:
            continue
        name = "decode again" if k == "frames again" else k
        part = f"{name} {ms[k]:.1f}"
        if k == "perception" and any(p in ms for p in _PERCEPTION):
            part += " (" + ", ".join(f"{p} {ms[p]:.1f}" for p in _PERCEPTION if p in ms) + ")"
        parts.append(part)
    per = 1e3 * wall_s / n
    return (f"stages, ms per frame: {', '.join(parts)}; {per:.1f} ms per frame in all "
            f"({1e3 / per if per > 0 else 0:.1f} fps over {frames} frames)")


def _run(corrector, src, sink, und, focal_at, inp: str, *, staged: bool = True,
         threads: int | None = None) -> float:
    """Every frame through the corrector (`Corrector.run`: with `staged`, decoding, perception
    and the solve each in a thread of its own, rendering on this one) and each corrected frame
    to the sink, encoded in a thread too; full mode: the frames again for the second pass.
    Returns the seconds spent encoding."""
    originals = sink.wants_originals

    def decoded():
        for i, (img, pts) in enumerate(src.frames()):
            check()  # the safe points: between frames
            yield i, (und(img) if und is not None else img), Meta(pts, img if originals else None)

    full = corrector.needs_frames_again

    def inputs():
        for i, frame, meta in decoded():
            if full:
                meta = Meta(meta.pts, None)  # the first pass keeps nothing big
            yield FrameInput(frame, focal_at(i), meta=meta)

    again = ((frame, meta) for _, frame, meta in decoded()) if full else None
    clock = StageClock()
    writer = Behind(sink.write, name="jaxwarp-encode", clock=clock) if staged else None

    def write(rec):
        if writer is not None:
            return writer.put(rec)
        t = time.perf_counter()
        sink.write(rec)
        clock.add("encode", time.perf_counter() - t)

    if staged:
        threads = threads or _perception_threads()
    try:
        with contextlib.closing(corrector.run(inputs(), frames_again=again, staged=staged,
                                              threads=threads if staged else None)) as records:
            for rec in records:
                check()
                write(rec)
        if writer is not None:
            writer.close()
    except ValueError as exc:  # no frames, or the second pass decoded another number of them
        if writer is not None:
            writer.abort()
        if corrector.stats.frames_in == 0:
            raise CLIError(f"{inp} has no decodable frames") from exc
        raise CLIError(f"{inp}: {exc}") from exc
    except BaseException:
        if writer is not None:
            writer.abort()  # nothing writes to the partial file while it is removed
        raise
    return clock.seconds.get("encode", 0.0)


def _perception_threads() -> int:
    """The threads OpenCV and onnxruntime get beside the solve: half the cores (the solve's XLA
    pool keeps all of them, as JAX starts it)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, cores // 2)


def _correct_photo(args) -> int:
    if not V.is_image_path(args.output):
        raise CLIError(f"a photo's output must be an image file ({', '.join(V.IMAGE_EXTENSIONS)})")
    original = img = V.read_image(args.input)
    h, w = img.shape[:2]
    und = make_undistorter(args, w, h)
    focal, source = focal_from_args(args, h, w, exif_source=args.input)
    if und is not None:
        img = und(img)
        if focal is None:
            focal, source = und.focal, "undistortion camera matrix"
    if focal is None:
        raise CLIError(f"no focal length for {args.input}: no EXIF focal; give --fov, "
                       f"--focal-px or --focal-35mm")
    say(args, f"focal {focal:.1f} px ({source}), diagonal FOV "
              f"{fov_from_focal(focal, h, w):.1f} deg")
    observers = [Checkpoints()]
    if args.debug:
        from ..debug import DebugWriter

        observers.append(DebugWriter(args.debug, every=1, method=args.method))
    # one frame: the joint solve of `correct_image` (lines included), whatever --mode says
    corrector = make_corrector(args, mode="full", observers=observers, n_frames=1)
    recs = corrector.push(img, focal)
    recs += list(corrector.finish())
    check()
    out = recs[0].frame
    V.write_image(args.output, out, exif_from=args.input)
    if args.side_by_side is not None:
        from ..debug import comparison_pair

        sbs = args.side_by_side or os.path.splitext(args.output)[0] + "_side_by_side.png"
        V.write_image(sbs, comparison_pair(original, out, args.method))
    say(args, f"wrote {args.output}")
    return 0
