"""The command line's arguments and help texts (nothing here imports the core)."""

from __future__ import annotations

import argparse

from .. import baselines as B
from .._config import PRESETS
from ._common import MODES

__all__ = ["build_parser", "add_correction_flags"]

_MODE_HELP = (
    "full: the whole video jointly, two passes over it (the steadiest; default); sequential: "
    "streams with --lookahead frames of latency, each frame's predecessor held at the mesh "
    "already shown (the steadiest streaming mode); window: the paper's window of --past free "
    "past frames and --lookahead future ones (it re-solves frames already shown and wobbles "
    "more); per_frame: each frame alone (Shih et al. 2019)")
_STRENGTH_HELP = "0..1: blend between no correction (0) and the full correction (1; default)"
_EPILOG = ("exit status: 0 done, 1 error (one line on stderr, no output left), 2 bad usage, "
           "130 interrupted (Ctrl-C), 143 terminated (SIGTERM); an interrupted run removes its "
           "partial output")


def _set_option(text: str) -> tuple[str, float]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    try:
        val = int(v) if v.strip().lstrip("-").isdigit() else float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{k}: not a number: {v!r}")
    return k.strip(), val


def _taps(text: str):
    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        if len(parts) == 1:
            return int(parts[0])
        return [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--fir-taps: expected a count or numbers, got {text!r}")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 640x480, got {text!r}")
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"the clip must be at least 16x16, got {text!r}")
    return w, h


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _solver_options(g) -> None:
    g.add_argument("--preset", default="default", choices=sorted(PRESETS),
                   help="solver preset: default (ours, 64 cells across) or paper (the paper's "
                        "33x25 mesh and weights)")
    g.add_argument("--set", type=_set_option, action="append", metavar="NAME=VALUE",
                   help="override a solver setting (a Config field), e.g. --set face=8 --set "
                        "rows=49")


def add_correction_flags(c, *, batch: bool = False) -> None:
    """The correction flags (focal length, method, lens undistortion, input, output), shared by
    `correct` and `batch`. `batch=True` leaves out what concerns one file only (--fps of image
    sequences, --debug) and makes --side-by-side a switch (each video's goes beside its output)."""
    photos = "" if batch else "photos fall back to EXIF, "
    g = c.add_argument_group(f"focal length (one of; {photos}videos fall back to their "
                             f"metadata)")
    g.add_argument("--fov", type=float, metavar="DEG", help="diagonal field of view in degrees")
    g.add_argument("--focal-px", type=float, metavar="PX", help="focal length in pixels")
    g.add_argument("--focal-35mm", type=float, metavar="MM",
                   help="35 mm-equivalent focal length")
    g.add_argument("--focal-file", metavar="FILE",
                   help="per-frame focal for zoom: one value a line, or 'frame value' pairs "
                        "(interpolated)")
    g.add_argument("--focal-file-unit", choices=("px", "35mm", "fov"), default="px",
                   help="unit of the focal file's values (default px)")
    g.add_argument("--sensor-width-mm", type=float, metavar="MM",
                   help="sensor width for an EXIF FocalLength without FocalLengthIn35mmFilm")
    m = c.add_argument_group("method")
    m.add_argument("--method", choices=B.METHODS, default="ours",
                   help="ours (default), a global projection, or Shih et al. 2019 per frame "
                        "(shih) and with a temporal FIR filter (shih-fir): the paper's "
                        "comparisons")
    m.add_argument("--mode", choices=MODES, default="full", help=_MODE_HELP)
    m.add_argument("--past", type=int, default=8, help="window mode: past frames (default 8)")
    m.add_argument("--lookahead", type=int, default=8,
                   help="window / sequential: future frames, the latency in frames (default 8)")
    m.add_argument("--stride", type=int, default=1,
                   help="window / sequential: frames emitted per solve (default 1); S is about "
                        "S times faster, frame n + j of a run sees lookahead - j frames ahead")
    m.add_argument("--backfill", type=int, default=None, metavar="N",
                   help="frames a face found late is followed back by optical flow, so a head "
                        "that walks in is corrected from its first frame (default: 24 in full "
                        "mode, at most 256 MB of frames; 0 in the streaming modes, where it "
                        "adds N frames of latency; 0 turns it off)")
    _solver_options(m)
    m.add_argument("--strength", type=float, default=1.0, help=_STRENGTH_HELP)
    m.add_argument("--fit", choices=B.FITS, default="crop",
                   help="global projections: crop to a full frame (default), pad, or none")
    m.add_argument("--pannini-d", type=float, default=1.0, help="Pannini parameter d (1: classic)")
    m.add_argument("--zorin-barr-lambda", type=float, default=0.5,
                   help="Zorin-Barr blend: 1 perspective .. 0 stereographic (default 0.5)")
    m.add_argument("--fir-taps", type=_taps, default=None,
                   help="shih-fir: odd tap count (box) or comma-separated taps "
                        "(default 1,6,15,20,15,6,1)")
    u = c.add_argument_group("lens undistortion (optional pre-step)")
    u.add_argument("--undistort", metavar="CALIB",
                   help="JSON or OpenCV YAML/XML with camera_matrix and distortion coefficients")
    u.add_argument("--fisheye", action="store_true", help="the calibration is OpenCV's fisheye "
                   "model (4 coefficients)")
    u.add_argument("--undistort-balance", type=float, default=0.0,
                   help="0: crop to valid pixels (default) .. 1: keep all source pixels")
    i = c.add_argument_group("input")
    i.add_argument("--allow-truncated", action="store_true",
                   help="accept a video that decodes to fewer frames than its container "
                        "declares (a cut-off download); without it that is an error")
    o = c.add_argument_group("output")
    if batch:
        c.set_defaults(fps=30.0, debug=None, debug_every=None)
        o.add_argument("--side-by-side", action="store_const", const="", default=None,
                       help="also write input | output, labelled, beside each output as "
                            "NAME_side_by_side.EXT")
    else:
        i.add_argument("--fps", type=float, default=30.0, help="frame rate of image sequences")
        o.add_argument("--side-by-side", nargs="?", const="", default=None, metavar="PATH",
                       help="also write input | output, labelled (default OUT_side_by_side.EXT)")
        o.add_argument("--debug", metavar="DIR", help="write overlays (face regions, boxes, "
                       "lines, mesh), the faces' similarity plot and CSV, and the meshes to DIR")
        o.add_argument("--debug-every", type=int, default=None, metavar="N",
                       help="overlay every N-th frame (default: every 15th, at most about 50)")
    o.add_argument("--codec", default=None, help="video encoder (default: as the input: "
                   "libx264 for H.264, libx265 for HEVC)")
    o.add_argument("--crf", type=int, default=18, help="x264/x265 quality (default 18)")
    o.add_argument("--x264-preset", default="medium", help="x264/x265 speed preset")
    o.add_argument("--no-audio", action="store_true", help="drop the audio")
    o.add_argument("-q", "--quiet", action="store_true", help="no progress bar or messages")
    if batch:
        c.set_defaults(timings=False)  # the report gives each video's times
    else:
        o.add_argument("--timings", action="store_true", help="at the end, print each stage's "
                       "time per frame and the frames per second")


def _correct_parser(sub) -> None:
    c = sub.add_parser(
        "correct", help="correct a video, an image sequence or a photo", epilog=_EPILOG,
        description="Correct the face distortion of a wide-angle video (mp4/mov/mkv, "
        "H.264/HEVC), image sequence or photo. Audio, fps, timestamps and rotation are kept; "
        "the output appears under its name only when it is complete.")
    c.add_argument("input", metavar="IN", help="a video file, an image sequence (a folder, a "
                   "glob or a %%04d pattern) or a photo (.jpg, .png, ...)")
    c.add_argument("output", metavar="OUT", help="a video file for a video or a sequence "
                   "(its extension picks the container), a folder for PNG frames of a "
                   "sequence, an image file for a photo")
    add_correction_flags(c)
    c.set_defaults(command="correct")


_BATCH_EPILOG = ("exit status: 0 every video done (or done before), 1 a video failed (its "
                 "reason is in DIR/report.csv) or the batch could not start, 2 bad usage, 130 "
                 "interrupted (Ctrl-C), 143 terminated (SIGTERM); an interrupted batch keeps "
                 "the videos it finished and leaves no partial files")


def _batch_parser(sub) -> None:
    b = sub.add_parser(
        "batch", help="correct many videos, on this machine or on a Ray cluster",
        epilog=_BATCH_EPILOG,
        description="Correct many videos with the settings of `jaxwarp correct`. Outputs mirror "
        "the inputs' names under DIR; DIR/manifest.json makes a rerun skip what is done and "
        "redo what changed or failed; DIR/report.json and report.csv say per video what was "
        "done. Each worker keeps its models and compiled solver from video to video.")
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
                   help="share a video longer than 1.5 x FRAMES among the workers in segments "
                        "of about FRAMES frames: they perceive and render their segments in "
                        "parallel, one joint solve makes the meshes (mode full, method ours; "
                        "default 0: one worker per video)")
    e.add_argument("--split-warmup", type=int, default=None, metavar="FRAMES",
                   help="frames each segment perceives before its first one, so that its "
                        "trackers settle and its face tracks can be matched to the segment "
                        "before (default and least: the perception's window, the frames that a "
                        "frame's lines depend on; a shorter one is raised to it)")
    r = b.add_argument_group("batch")
    r.add_argument("--redo", action="store_true",
                   help="correct every input again, whatever the manifest says")
    r.add_argument("--save-meshes", action="store_true",
                   help="also write each output's meshes to OUTPUT.meshes.npy (float32, "
                        "frames x rows x cols x 2)")
    add_correction_flags(b, batch=True)
    b.set_defaults(command="batch")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="jaxwarp", epilog=_EPILOG, description="Correct face distortion in "
                "wide-angle videos and photos (Lai, Shih, Liang, Yang).")
    from .. import __version__

    p.add_argument("--version", action="version", version=f"jaxwarp {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _correct_parser(sub)
    _batch_parser(sub)

    d = sub.add_parser("demo", help="correct the built-in synthetic wide-angle clip",
                       description="Render the built-in synthetic wide-angle clip (heads walking "
                       "toward the corners of a brick wall, 105 deg), correct it with the "
                       "scene's own faces, masks and lines (no detector, no network) and write "
                       "input, output and side-by-side videos, a before/after image, the "
                       "paper's comparison grid, the similarity plot and an overlay.")
    d.add_argument("--out-dir", default="jaxwarp_demo", help="where to write (default "
                   "./jaxwarp_demo)")
    d.add_argument("--frames", type=int, default=None, help="clip length (default: the scene's, "
                   "60 frames)")
    d.add_argument("--size", type=_size, default=(640, 480), metavar="WxH",
                   help="clip size (default 640x480)")
    d.add_argument("--mode", choices=MODES, default="full", help=_MODE_HELP)
    d.add_argument("--strength", type=float, default=1.0, help=_STRENGTH_HELP)
    _solver_options(d)
    d.add_argument("-q", "--quiet", action="store_true", help="no messages")
    d.set_defaults(command="demo")

    i = sub.add_parser("info", help="print a video's or photo's metadata",
                       description="Print what jaxwarp reads from IN: size, display rotation, "
                       "frame count, fps, duration, audio, and the focal length from EXIF or "
                       "the container's metadata (the focal `correct` falls back to).")
    i.add_argument("input", metavar="IN", help="a video file or a photo")
    i.set_defaults(command="info", quiet=False)
    return p
