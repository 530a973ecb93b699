"""The `jaxwarp` command line: `jaxwarp correct IN OUT`, `jaxwarp demo`, `jaxwarp info IN`.

Videos are streamed: frames are decoded, processed and encoded as they go. `--mode window`,
`sequential` and `per_frame` make one pass holding about past + lookahead frames; `--mode full`
makes two passes (perception keeps a compact record per frame: faces, cropped face regions, line
segments; then the joint solve runs block by block and each block's frames are decoded again,
rendered and written as it is solved), so memory stays flat in the video's length. The output is
written to a temporary file beside OUT and renamed at the end; the audio is copied untouched; fps,
timestamps, rotation and container tags are kept.

Errors are one line on stderr and a non-zero exit status (1; 2 for usage errors; 130 when
interrupted).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterator, Sequence

import numpy as np

from . import baselines as B
from . import video as V
from .projection import focal_from_35mm, focal_from_fov, fov_from_focal, uniform_grid

__all__ = ["main", "build_parser", "add_correction_flags", "CLIError", "read_focal_file",
           "Undistorter"]

MODES = ("full", "window", "sequential", "per_frame")


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 1."""


# --------------------------------------------------------------------------------------------
# Focal length
# --------------------------------------------------------------------------------------------


def read_focal_file(path: str, n_frames: int, height: int, width: int,
                    unit: str = "px") -> np.ndarray:
    """Per-frame focal lengths (px) from a text file, for zoom.

    One value per line (frame 0, 1, ...), or `frame value` pairs (comma or space separated);
    `#` starts a comment; a first line naming the unit (`px`, `35mm`, `fov`) overrides `unit`.
    Pairs are interpolated linearly between the frames given (held at the ends); a plain list
    shorter than the video holds its last value.
    """
    try:
        with open(path) as fh:
            text = fh.read()
    except OSError as exc:
        raise CLIError(f"cannot read focal file {path}: {exc.strerror or exc}") from exc
    idx, vals = [], []
    for ln, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [p for p in line.replace(",", " ").replace(";", " ").split() if p]
        low = [p.lower() for p in parts]
        if not idx and not vals and any(p in ("px", "35mm", "fov", "focal_px", "focal_35mm",
                                                "fov_deg", "frame") for p in low):
            for p in low:
                if p in ("px", "focal_px"):
                    unit = "px"
                elif p in ("35mm", "focal_35mm"):
                    unit = "35mm"
                elif p in ("fov", "fov_deg"):
                    unit = "fov"
            continue
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            raise CLIError(f"focal file {path}, line {ln}: not a number: {raw.strip()!r}")
        if len(nums) == 1:
            if idx:
                raise CLIError(f"focal file {path}, line {ln}: mixes 'frame value' pairs and "
                               f"plain values")
            vals.append(nums[0])
        elif len(nums) == 2:
            if vals and not idx:
                raise CLIError(f"focal file {path}, line {ln}: mixes plain values and pairs")
            idx.append(nums[0])
            vals.append(nums[1])
        else:
            raise CLIError(f"focal file {path}, line {ln}: expected 'value' or 'frame value'")
    if not vals:
        raise CLIError(f"focal file {path} has no values")
    conv = {"px": lambda v: v, "35mm": lambda v: focal_from_35mm(v, height, width),
            "fov": lambda v: focal_from_fov(v, height, width)}.get(unit)
    if conv is None:
        raise CLIError(f"unknown focal unit {unit!r}: use px, 35mm or fov")
    try:
        f = np.array([conv(v) for v in vals], dtype=np.float64)
    except ValueError as exc:
        raise CLIError(f"focal file {path}: {exc}") from exc
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise CLIError(f"focal file {path}: focal lengths must be positive")
    n = max(int(n_frames), 1)
    if idx:
        order = np.argsort(idx)
        return np.interp(np.arange(n), np.asarray(idx)[order], f[order])
    out = np.empty(n)
    m = min(n, len(f))
    out[:m] = f[:m]
    out[m:] = f[-1]
    return out


def _focal_from_args(args, height: int, width: int, *, exif_source: str | None = None,
                     info: V.VideoInfo | None = None) -> tuple[float | None, str]:
    given = [a for a in ("fov", "focal_px", "focal_35mm") if getattr(args, a, None) is not None]
    if len(given) > 1:
        raise CLIError("give the focal one way only: --fov, --focal-px or --focal-35mm")
    try:
        if args.fov is not None:
            return focal_from_fov(args.fov, height, width), f"--fov {args.fov:g} deg"
        if args.focal_px is not None:
            if not (args.focal_px > 0 and math.isfinite(args.focal_px)):
                raise CLIError(f"--focal-px must be positive, got {args.focal_px:g}")
            return float(args.focal_px), f"--focal-px {args.focal_px:g}"
        if args.focal_35mm is not None:
            return focal_from_35mm(args.focal_35mm, height, width), (
                f"--focal-35mm {args.focal_35mm:g}")
    except ValueError as exc:
        raise CLIError(str(exc)) from exc
    if exif_source is not None:
        got = V.exif_focal_px(exif_source, width, height,
                              sensor_width_mm=getattr(args, "sensor_width_mm", None))
        if got is not None:
            return got
    if info is not None:
        f35 = V.metadata_focal_35mm(info)
        if f35:
            return focal_from_35mm(f35, height, width), f"metadata 35 mm focal {f35:g} mm"
    return None, ""


# --------------------------------------------------------------------------------------------
# Lens undistortion
# --------------------------------------------------------------------------------------------


class Undistorter:
    """Remove lens distortion with OpenCV before the correction (the paper assumes perspective
    input). The new perspective camera has its principal point at the frame centre (jaxwarp's
    optical centre) and focal `focal` px, which then is the focal of the correction."""

    def __init__(self, K: np.ndarray, D: np.ndarray, width: int, height: int, *,
                 fisheye: bool = False, balance: float = 0.0, calib_size=None):
        import cv2

        K = np.asarray(K, dtype=np.float64).reshape(3, 3).copy()
        D = np.asarray(D, dtype=np.float64).reshape(-1)
        if calib_size is not None and tuple(calib_size) != (width, height):
            sx, sy = width / calib_size[0], height / calib_size[1]
            K[0, :] *= sx
            K[1, :] *= sy
        size = (int(width), int(height))
        if fisheye:
            if D.size != 4:
                raise CLIError(f"the fisheye model needs 4 distortion coefficients, got {D.size}")
            newK = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
                K, D.reshape(4, 1), size, np.eye(3), balance=float(balance))
        else:
            if D.size not in (4, 5, 8, 12, 14):
                raise CLIError(f"OpenCV distortion needs 4, 5, 8, 12 or 14 coefficients, got "
                               f"{D.size}")
            newK, _ = cv2.getOptimalNewCameraMatrix(K, D, size, float(balance), size)
        f = 0.5 * (newK[0, 0] + newK[1, 1])
        newK = np.array([[f, 0, 0.5 * width - 0.5], [0, f, 0.5 * height - 0.5], [0, 0, 1.0]])
        if fisheye:
            mx, my = cv2.fisheye.initUndistortRectifyMap(K, D.reshape(4, 1), np.eye(3), newK, size,
                                                         cv2.CV_32FC1)
        else:
            mx, my = cv2.initUndistortRectifyMap(K, D, None, newK, size, cv2.CV_32FC1)
        self.map_x, self.map_y = mx, my
        self.focal = float(f)
        self.newK = newK

    @classmethod
    def from_file(cls, path: str, width: int, height: int, *, fisheye: bool | None = None,
                  balance: float = 0.0) -> "Undistorter":
        """Read camera matrix and distortion from JSON ({"camera_matrix" | "K": 3x3,
        "dist_coeffs" | "D": [...], "model": "fisheye"|"pinhole", "image_size": [w, h]}) or an
        OpenCV FileStorage YAML/XML (camera_matrix, distortion_coefficients)."""
        import cv2

        if not os.path.isfile(path):
            raise CLIError(f"cannot read calibration {path}: no such file")
        K = D = None
        model = None
        size = None
        if path.lower().endswith(".json"):
            try:
                with open(path) as fh:
                    d = json.load(fh)
            except (OSError, ValueError) as exc:
                raise CLIError(f"cannot read calibration {path}: {exc}") from exc
            K = d.get("camera_matrix", d.get("K"))
            D = d.get("dist_coeffs", d.get("distortion_coefficients", d.get("D")))
            model = d.get("model")
            size = d.get("image_size")
        else:
            fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
            if not fs.isOpened():
                raise CLIError(f"cannot read calibration {path}: not an OpenCV YAML/XML/JSON file")
            for name in ("camera_matrix", "K", "cameraMatrix"):
                n = fs.getNode(name)
                if not n.empty():
                    K = n.mat()
                    break
            for name in ("distortion_coefficients", "dist_coeffs", "D", "distCoeffs"):
                n = fs.getNode(name)
                if not n.empty():
                    D = n.mat()
                    break
            n = fs.getNode("model")
            if not n.empty():
                model = n.string()
            w, h = fs.getNode("image_width"), fs.getNode("image_height")
            if not w.empty() and not h.empty():
                size = (int(w.real()), int(h.real()))
            fs.release()
        if K is None or D is None:
            raise CLIError(f"calibration {path} needs a camera matrix and distortion coefficients")
        try:
            K = np.asarray(K, dtype=np.float64).reshape(3, 3)
            D = np.asarray(D, dtype=np.float64).reshape(-1)
        except ValueError as exc:
            raise CLIError(f"calibration {path}: camera matrix must be 3x3") from exc
        fe = fisheye if fisheye is not None else (str(model or "").lower() == "fisheye")
        return cls(K, D, width, height, fisheye=fe, balance=balance, calib_size=size)

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        import cv2

        return cv2.remap(frame, self.map_x, self.map_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT)


# --------------------------------------------------------------------------------------------
# Processors: frames in, (frame, mesh) out, one output per input, in order
# --------------------------------------------------------------------------------------------


@dataclass
class Item:
    index: int
    frame: np.ndarray              # the frame that is corrected (after undistortion)
    original: np.ndarray           # the input as decoded (for side-by-side)
    pts: int | None
    focal: float
    faces: list = field(default_factory=list)
    mask: np.ndarray | None = None
    lines: np.ndarray | None = None
    out: np.ndarray | None = None
    mesh: np.ndarray | None = None


def _faces_list(faces) -> list:
    if faces is None:
        return []
    out = []
    for f in faces:
        if hasattr(f, "track_id"):
            box = getattr(f, "box", None)
            if box is None:
                box = (f.x0, f.y0, f.x1, f.y1)
            out.append((int(f.track_id), *[float(v) for v in box]))
        else:
            out.append((int(f[0]), float(f[1]), float(f[2]), float(f[3]), float(f[4])))
    return out


def _blend(mesh: np.ndarray, grid: np.ndarray, strength: float) -> np.ndarray:
    if strength == 1.0:
        return mesh
    return grid + strength * (np.asarray(mesh, dtype=np.float64) - grid)


class GlobalProcessor:
    """A global projection: output right away."""

    def __init__(self, method: str, height: int, width: int, args):
        self.warp = B.GlobalWarp(method, height, width, fit=args.fit, strength=args.strength,
                                 pannini_d=args.pannini_d,
                                 zorin_barr_lambda=args.zorin_barr_lambda)
        self.rows, self.cols = _debug_mesh_size(height, width)

    def push(self, item: Item) -> list[Item]:
        item.out = self.warp(item.frame, item.focal)
        item.mesh = self.warp.mesh(item.focal, self.rows, self.cols)
        return [item]

    def finish(self) -> list[Item]:
        return []

    similarity = None


def _debug_mesh_size(height: int, width: int) -> tuple[int, int]:
    cells = 32
    h = max(height, width) / cells
    return max(2, int(round(height / h)) + 1), max(2, int(round(width / h)) + 1)


class _Core:
    """The core API (`jaxwarp.make_config`, `frame_data`, `StreamingSolver`, `solve_meshes`,
    `render.render_frame`, `perception.Perception`), imported on first use."""

    def __init__(self, height: int, width: int, args, *, need_perception: bool = True):
        try:
            import jaxwarp as jw
            from jaxwarp import render
        except ImportError as exc:
            raise CLIError(f"the jaxwarp core is not available: {exc}") from exc
        for name in ("make_config", "frame_data", "compact_frame", "solve_meshes",
                     "full_segments", "StreamingSolver"):
            if not hasattr(jw, name):
                raise CLIError(f"the jaxwarp core has no {name}(); this build cannot run "
                               f"--method {args.method}")
        self.jw, self.render = jw, render
        overrides = dict(args.set or {})
        try:
            self.cfg = jw.make_config(preset=args.preset, height=height, width=width, **overrides)
        except (TypeError, ValueError) as exc:
            raise CLIError(str(exc)) from exc
        self.grid = uniform_grid(height, width, self.cfg.rows, self.cfg.cols)
        self.perception = None
        if need_perception:
            try:
                from jaxwarp.perception import Perception
            except ImportError as exc:
                raise CLIError(f"face detection is not available: {exc}") from exc
            self.perception = Perception()

    def observe(self, item: Item) -> None:
        obs = self.perception.process(item.frame)
        item.faces = _faces_list(getattr(obs, "faces", None))
        item.mask = getattr(obs, "mask", None)
        lines = getattr(obs, "lines", None)
        item.lines = None if lines is None else np.asarray(lines, dtype=np.float64).reshape(-1, 4)

    def frame_data(self, item: Item):
        return self.jw.frame_data(self.cfg, item.focal, item.faces, item.mask, item.lines)

    def compact_frame(self, item: Item):
        """The frame's energy data kept small (full mode's first pass)."""
        return self.jw.compact_frame(self.cfg, item.focal, item.faces, item.mask, item.lines)

    def full_segments(self, records):
        """The joint solve of all frames, one segment of meshes at a time, in order."""
        try:
            yield from self.jw.full_segments(self.cfg, records)
        except (TypeError, ValueError) as exc:
            raise CLIError(str(exc)) from exc

    def render_frame(self, frame: np.ndarray, mesh: np.ndarray) -> np.ndarray:
        return self.render.render_frame(frame, mesh)


class StreamingProcessor:
    """Ours in window / sequential / per_frame mode, and Shih et al. (per frame, optional FIR):
    one pass, holding the frames whose meshes are not out yet (about lookahead + FIR delay)."""

    def __init__(self, core: _Core, mode: str, args, fir_taps=None):
        self.core = core
        try:
            self.solver = core.jw.StreamingSolver(core.cfg, mode=mode, past=args.past,
                                                  lookahead=args.lookahead, stride=args.stride)
        except (TypeError, ValueError) as exc:
            raise CLIError(str(exc)) from exc
        self.fir = B.FIRMeshFilter(fir_taps) if fir_taps is not None else None
        self.pending: dict[int, Item] = {}
        self.strength = args.strength
        self.keep_observations = bool(args.debug)

    def _emit(self, meshes) -> list[Item]:
        if self.fir is not None:
            filtered = []
            for idx, mesh in meshes:
                filtered.extend(self.fir.push(idx, mesh))
            meshes = filtered
        out = []
        for idx, mesh in meshes:
            it = self.pending.pop(idx)
            it.mesh = _blend(mesh, self.core.grid, self.strength)
            it.out = self.core.render_frame(it.frame, it.mesh)
            out.append(it)
        return out

    def push(self, item: Item) -> list[Item]:
        self.core.observe(item)
        self.pending[item.index] = item
        fd = self.core.frame_data(item)
        if not self.keep_observations:
            item.mask = None  # only the debug overlays need it once the frame data exists
        return self._emit(self.solver.push(fd))

    def finish(self) -> list[Item]:
        out = self._emit(self.solver.finish())
        if self.fir is not None:
            for idx, mesh in self.fir.finish():
                it = self.pending.pop(idx)
                it.mesh = _blend(mesh, self.core.grid, self.strength)
                it.out = self.core.render_frame(it.frame, it.mesh)
                out.append(it)
        if self.pending:
            raise CLIError(f"the solver returned no mesh for {len(self.pending)} frame(s)")
        return sorted(out, key=lambda it: it.index)

    @property
    def similarity(self):
        return getattr(self.solver, "similarity", None)


# --------------------------------------------------------------------------------------------
# Sources and sinks
# --------------------------------------------------------------------------------------------


class _VideoSource:
    def __init__(self, path: str):
        self.path = path
        self.info = V.probe(path)
        self.width, self.height = self.info.display_size
        self.n = self.info.frame_count
        self.fps = self.info.fps

    def frames(self) -> Iterator[tuple[np.ndarray, int | None]]:
        reader = V.VideoReader(self.path, upright=True, info=self.info)
        for fr in reader.frames():
            yield fr.image, fr.pts


class _SequenceSource:
    def __init__(self, spec: str, fps: float):
        self.seq = V.ImageSequence(spec)
        self.path = spec
        self.info = None
        self.width, self.height = self.seq.width, self.seq.height
        self.n = len(self.seq)
        self.fps = fps

    def frames(self):
        for img in self.seq:
            yield img, None


class _Sink:
    """OUT (video or image folder) plus the optional side-by-side video."""

    def __init__(self, out: str, src, args):
        self.video = None
        self.sbs = None
        self.dir = None
        self.names = None
        kw = dict(codec=args.codec, crf=args.crf, preset=args.x264_preset)
        w, h = src.width, src.height
        if src.info is not None:
            kw_src = dict(source=src.info, upright=True, copy_audio=not args.no_audio)
        else:
            kw_src = dict(fps=src.fps)
        ext = os.path.splitext(out)[1].lower()
        if src.info is not None or ext in V.VIDEO_EXTENSIONS:
            if ext not in V.VIDEO_EXTENSIONS:
                raise CLIError(f"cannot write {out}: the output of a video must be a video file "
                               f"({', '.join(V.VIDEO_EXTENSIONS)})")
            self.video = V.VideoWriter(out, w, h, **kw, **kw_src)
        else:
            if V.is_image_path(out):
                raise CLIError(f"cannot write {out}: an image sequence goes to a folder or a "
                               f"video file")
            os.makedirs(out, exist_ok=True)
            self.dir = out
            self.names = [os.path.splitext(os.path.basename(p))[0] + ".png"
                          for p in src.seq.paths]
        sbs = args.side_by_side
        if sbs is not None:
            if sbs == "":
                base, ext = os.path.splitext(out if self.video is not None else out.rstrip("/"))
                sbs = base + "_side_by_side" + (ext if self.video is not None else ".mp4")
            if os.path.abspath(sbs) in (os.path.abspath(src.path), os.path.abspath(out)):
                raise CLIError("--side-by-side path must differ from the input and the output")
            sw = 2 * w + (2 * w) % 2
            self.sbs = V.VideoWriter(sbs, sw, h, **kw, **kw_src)
            self.sbs_path = sbs

    def write(self, item: Item) -> None:
        if self.video is not None:
            self.video.write(item.out, item.pts)
        else:
            V.write_image(os.path.join(self.dir, self.names[item.index]), item.out)
        if self.sbs is not None:
            from .debug import side_by_side

            img = side_by_side(item.original, item.out)
            if img.shape[1] != self.sbs.width:
                img = np.pad(img, ((0, 0), (0, self.sbs.width - img.shape[1]), (0, 0)))
            self.sbs.write(img, item.pts)

    def close(self) -> None:
        if self.video is not None:
            self.video.close()
        if self.sbs is not None:
            self.sbs.close()

    def abort(self) -> None:
        for w in (self.video, self.sbs):
            if w is not None:
                w.abort()


# --------------------------------------------------------------------------------------------
# correct
# --------------------------------------------------------------------------------------------


def _progress(total: int | None, desc: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total or None, desc=desc, unit="frame", disable=quiet, dynamic_ncols=True,
                leave=True, file=sys.stderr)


def _check_paths(inp: str, out: str) -> None:
    a, b = os.path.abspath(inp), os.path.abspath(out)
    if a == b or (os.path.exists(out) and os.path.exists(inp) and os.path.samefile(inp, out)):
        raise CLIError(f"the output {out} is the input; choose another output path")
    parent = os.path.dirname(b)
    if not os.path.isdir(parent):
        raise CLIError(f"cannot write {out}: folder {parent} does not exist")


def _correct_photo(args) -> int:
    if not V.is_image_path(args.output):
        raise CLIError(f"a photo's output must be an image file ({', '.join(V.IMAGE_EXTENSIONS)})")
    img = V.read_image(args.input)
    h, w = img.shape[:2]
    und = _make_undistorter(args, w, h)
    focal, source = _focal_from_args(args, h, w, exif_source=args.input)
    if und is not None:
        img = und(img)
        if focal is None:
            focal, source = und.focal, "undistortion camera matrix"
    if focal is None:
        raise CLIError(f"no focal length for {args.input}: no EXIF focal; give --fov, "
                       f"--focal-px or --focal-35mm")
    _say(args, f"focal {focal:.1f} px ({source}), diagonal FOV {fov_from_focal(focal, h, w):.1f} deg")
    mesh = None
    faces = mask = lines = None
    if args.method in B.GLOBAL_METHODS:
        gw = B.GlobalWarp(args.method, h, w, fit=args.fit, strength=args.strength,
                          pannini_d=args.pannini_d, zorin_barr_lambda=args.zorin_barr_lambda)
        out = gw(img, focal)
        r, c = _debug_mesh_size(h, w)
        mesh = gw.mesh(focal, r, c)
        grid = uniform_grid(h, w, r, c)
        sim = None
    else:
        core = _Core(h, w, args)
        it = Item(0, img, img, None, focal)
        core.observe(it)
        faces, mask, lines = it.faces, it.mask, it.lines
        try:
            sol = core.jw.solve_meshes(core.cfg, [core.frame_data(it)], mode="per_frame",
                                       past=0, lookahead=0)
        except (TypeError, ValueError) as exc:
            raise CLIError(str(exc)) from exc
        mesh = _blend(np.asarray(sol.meshes[0]), core.grid, args.strength)
        out = core.render_frame(img, mesh)
        grid = core.grid
        sim = getattr(sol, "similarity", None)
    V.write_image(args.output, out, exif_from=args.input)
    if args.side_by_side is not None:
        from .debug import side_by_side

        sbs = args.side_by_side or os.path.splitext(args.output)[0] + "_side_by_side.png"
        V.write_image(sbs, side_by_side(img, out, labels=("input", args.method)))
    if args.debug:
        from .debug import DebugWriter
        from .projection import stereographic_mesh

        dw = DebugWriter(args.debug, every=1, method=args.method, grid=grid)
        dw.add(0, img, out, mesh, faces=faces, mask=mask, lines=lines,
               stereo_mesh=stereographic_mesh(grid, h, w, focal))
        dw.finish(sim, 1)
    _say(args, f"wrote {args.output}")
    return 0


def _make_undistorter(args, width: int, height: int):
    if not args.undistort:
        return None
    return Undistorter.from_file(args.undistort, width, height,
                                 fisheye=True if args.fisheye else None,
                                 balance=args.undistort_balance)


def _say(args, msg: str) -> None:
    if not args.quiet:
        print(f"jaxwarp: {msg}", file=sys.stderr)


def _focal_schedule(args, src, und) -> tuple[Callable[[int], float], str]:
    h, w = src.height, src.width
    if args.focal_file:
        if und is not None:
            raise CLIError("--focal-file and --undistort cannot be combined (the undistortion "
                           "fixes the focal)")
        f = read_focal_file(args.focal_file, max(src.n, 1), h, w, unit=args.focal_file_unit)
        return (lambda i: float(f[min(i, len(f) - 1)])), f"{args.focal_file} (per frame)"
    focal, source = _focal_from_args(args, h, w, info=src.info)
    if und is not None and focal is None:
        focal, source = und.focal, "undistortion camera matrix"
    if focal is None:
        raise CLIError(f"no focal length for {args.input}: give --fov, --focal-px, --focal-35mm "
                       f"or --focal-file")
    return (lambda i: focal), f"{focal:.1f} px ({source}), diagonal FOV " \
                             f"{fov_from_focal(focal, h, w):.1f} deg"


def cmd_correct(args) -> int:
    inp, out = args.input, args.output
    if not (0.0 <= args.strength <= 1.0):
        raise CLIError(f"--strength must be in [0, 1], got {args.strength:g}")
    if args.past < 0 or args.lookahead < 0:
        raise CLIError("--past and --lookahead must be >= 0")
    if args.stride != 1:  # the solver (and jax) is imported only when a stride is asked for
        from .solve import check_stride

        try:
            check_stride(args.stride, args.mode, args.lookahead)
        except ValueError as exc:
            raise CLIError(f"--stride: {exc} (--mode {args.mode})") from exc
    _check_paths(inp, out)
    if V.is_image_path(inp) and os.path.isfile(inp):
        return _correct_photo(args)
    if V.is_image_sequence(inp):
        src = _SequenceSource(inp, args.fps)
    else:
        if V.is_image_path(out):
            raise CLIError("a video's output must be a video file (.mp4, .mov, .mkv)")
        src = _VideoSource(inp)
    if src.info is not None and src.info.frame_count == 0:
        raise CLIError(f"{inp} has no video frames")
    und = _make_undistorter(args, src.width, src.height)
    focal_at, focal_desc = _focal_schedule(args, src, und)
    _say(args, f"{inp}: {src.width}x{src.height}, {src.n} frames at {float(src.fps):.3f} fps; "
               f"focal {focal_desc}; method {args.method}"
               + (f", mode {args.mode}" if args.method == "ours" else ""))

    method = args.method
    debug = None
    sink = _Sink(out, src, args)
    try:
        if method in B.GLOBAL_METHODS:
            proc = GlobalProcessor(method, src.height, src.width, args)
            grid = uniform_grid(src.height, src.width, proc.rows, proc.cols)
        else:
            core = _Core(src.height, src.width, args)
            grid = core.grid
            mode = "per_frame" if method in ("shih", "shih-fir") else args.mode
            taps = (args.fir_taps or B.DEFAULT_FIR_TAPS) if method == "shih-fir" else None
            proc = None if mode == "full" else StreamingProcessor(core, mode, args, taps)
        if args.debug:
            from .debug import DebugWriter

            every = args.debug_every or max(1, src.n // 100)
            debug = DebugWriter(args.debug, every=every, fps=float(src.fps), method=method,
                                grid=grid)
        if method not in B.GLOBAL_METHODS and mode == "full":
            n, sim = _run_full(core, src, sink, args, focal_at, und, debug)
        else:
            n, sim = _run_stream(proc, src, sink, args, focal_at, und, debug)
        if debug is not None:
            debug.finish(sim, n)
        sink.close()
    except BaseException:
        sink.abort()
        raise
    if src.info is not None and n != src.n:
        _say(args, f"note: decoded {n} frames, the container said {src.n}")
    _say(args, f"wrote {out} ({n} frames)" + (f" and {sink.sbs_path}" if sink.sbs else ""))
    if debug is not None:
        _say(args, f"debug files in {args.debug}")
    return 0


def _items(src, focal_at, und) -> Iterator[Item]:
    for i, (img, pts) in enumerate(src.frames()):
        frame = und(img) if und is not None else img
        yield Item(i, frame, img, pts, focal_at(i))


def _stereo(grid, h, w, focal):
    from .projection import stereographic_mesh

    return stereographic_mesh(grid, h, w, focal)


def _debug_add(debug, it: Item, grid) -> None:
    if debug is None:
        return
    debug.add(it.index, it.frame, it.out, it.mesh, faces=it.faces, mask=it.mask, lines=it.lines,
              stereo_mesh=_stereo(grid, it.frame.shape[0], it.frame.shape[1], it.focal))


def _run_stream(proc, src, sink, args, focal_at, und, debug) -> tuple[int, dict | None]:
    n = 0
    grid = debug.grid if debug is not None else None
    with _progress(src.n, "correcting", args.quiet) as bar:
        for item in _items(src, focal_at, und):
            for it in proc.push(item):
                _debug_add(debug, it, grid)
                sink.write(it)
                n += 1
                bar.update(1)
        for it in proc.finish():
            _debug_add(debug, it, grid)
            sink.write(it)
            n += 1
            bar.update(1)
    return n, proc.similarity


def _run_full(core: _Core, src, sink, args, focal_at, und, debug) -> tuple[int, dict | None]:
    """Full mode in two passes with memory flat in the video's length.

    Pass 1 decodes and runs perception, keeping a compact record per frame (a few kB). Pass 2
    solves the video jointly, segment by segment (`full_segments`), and as each segment's meshes
    come out decodes those frames again, renders and writes them: the meshes of the whole video
    are never held at once. The similarities (for the debug plots) are kept; they are small.
    """
    records = []
    obs_keep: dict[int, tuple] = {}  # debug only: faces of every frame; packed mask and lines
    with _progress(src.n, "analysing", args.quiet) as bar:
        for it in _items(src, focal_at, und):
            core.observe(it)
            records.append(core.compact_frame(it))
            if debug is not None:
                m = lines = None
                if it.index % debug.every == 0:
                    if it.mask is not None:
                        m = (np.packbits(np.asarray(it.mask, bool)), np.shape(it.mask))
                    lines = it.lines
                obs_keep[it.index] = (it.faces, m, lines)
            bar.update(1)
    if not records:
        raise CLIError(f"{args.input} has no decodable frames")
    core.perception = None  # its models are not needed again: their memory goes to the solve
    total = len(records)
    _say(args, f"solving {total} frames jointly (mode full) and rendering")
    sim: dict | None = {} if debug is not None else None
    converged = True
    n = 0
    second = _items(src, focal_at, und)
    with _progress(total, "rendering", args.quiet) as bar:
        for seg in core.full_segments(records):
            converged &= bool(getattr(seg, "converged", True))
            if sim is not None:
                _add_similarity(sim, seg, total)
            for mesh in seg.meshes:
                it = next(second, None)
                if it is None:
                    raise CLIError(f"{args.input} decoded to {n} frames on the second pass, "
                                   f"{total} on the first")
                it.mesh = _blend(np.asarray(mesh, dtype=np.float64), core.grid, args.strength)
                it.out = core.render_frame(it.frame, it.mesh)
                if debug is not None:
                    it.faces, m, it.lines = obs_keep.pop(it.index)
                    if m is not None:
                        it.mask = (np.unpackbits(m[0])[: int(np.prod(m[1]))]
                                   .reshape(m[1]).astype(bool))
                _debug_add(debug, it, core.grid)
                sink.write(it)
                n += 1
                bar.update(1)
    if next(second, None) is not None:
        raise CLIError(f"{args.input} decoded to more frames on the second pass than the "
                       f"{total} of the first")
    if n != total:
        raise CLIError(f"the solver returned {n} meshes for {total} frames")
    if not converged:
        _say(args, "warning: the solver did not fully converge")
    return n, sim


def _add_similarity(sim: dict, seg, total: int) -> None:
    """Copy a segment's per-track similarities into the whole video's (NaN where absent)."""
    for tid, rows in (getattr(seg, "similarity", None) or {}).items():
        if tid not in sim:
            sim[tid] = np.full((total, 4), np.nan)
        sim[tid][seg.start:seg.start + len(rows)] = rows


# --------------------------------------------------------------------------------------------
# demo
# --------------------------------------------------------------------------------------------


def cmd_demo(args) -> int:
    """Render the embedded synthetic wide-angle clip with faces, correct it (faces, masks and
    lines from the scene, no detector), and write input, output and side-by-side videos plus a
    before/after PNG."""
    try:
        from jaxwarp import synthetic
        import jaxwarp as jw
    except ImportError as exc:
        raise CLIError(f"the demo needs jaxwarp.synthetic and the core: {exc}") from exc
    os.makedirs(args.out_dir, exist_ok=True)
    kw = {}
    if args.frames:
        kw["n_frames"] = args.frames
    scene = _make_scene(synthetic, kw)
    frames = np.asarray(scene.frames)
    n, h, w = frames.shape[:3]
    focal = scene.focal
    _say(args, f"synthetic clip: {n} frames {w}x{h}, focal "
               f"{float(np.mean(focal)):.1f} px (diagonal FOV "
               f"{fov_from_focal(float(np.mean(focal)), h, w):.0f} deg)")
    fps = float(getattr(scene, "fps", 24) or 24)
    p_in = os.path.join(args.out_dir, "input.mp4")
    p_out = os.path.join(args.out_dir, "output.mp4")
    p_sbs = os.path.join(args.out_dir, "side_by_side.mp4")
    from .testing import tone_clip

    tone_clip(p_in, iter(frames), width=w, height=h, fps=fps, crf=16)
    faces = getattr(scene, "faces", None)
    masks = getattr(scene, "masks", None)
    lines = getattr(scene, "lines", None)
    _say(args, "correcting (mode full)")
    res = jw.correct_video(frames, focal, faces=faces, masks=masks, lines=lines,
                           mode=args.mode)
    outf = np.asarray(res.frames)
    if args.strength != 1.0:
        from jaxwarp import render

        grid = np.asarray(res.grid)
        outf = np.stack([render.render_frame(f, _blend(np.asarray(m), grid, args.strength))
                         for f, m in zip(frames, res.meshes)])
    info = V.probe(p_in)
    with V.VideoWriter(p_out, w, h, source=info, crf=16) as wr:
        for f in outf:
            wr.write(f)
    from .debug import label, side_by_side, plot_similarity, overlay_panel, _write_png

    with V.VideoWriter(p_sbs, 2 * w, h, source=info, crf=16) as wr:
        for a, b in zip(frames, outf):
            wr.write(side_by_side(a, b, labels=("input", "jaxwarp")))
    k = _demo_still_index(faces, n)
    p_png = os.path.join(args.out_dir, "before_after.png")
    _write_png(p_png, side_by_side(frames[k], outf[k], gap=8,
                                   labels=("input (perspective)", "jaxwarp")))
    written = [p_in, p_out, p_sbs, p_png]
    p_cmp = os.path.join(args.out_dir, "comparisons.png")
    _write_png(p_cmp, comparison_grid(frames[k], outf[k], float(np.atleast_1d(focal)[k]
                                                                if np.ndim(focal) else focal)))
    written.append(p_cmp)
    sim = getattr(res, "similarity", None)
    if sim:
        written.append(plot_similarity(sim, os.path.join(args.out_dir, "similarity.png"),
                                       fps=fps))
    fk = _faces_list(faces[k]) if faces is not None else []
    mk = None if masks is None else masks[k]
    lk = None if lines is None else lines[k]
    p_ov = os.path.join(args.out_dir, "overlay.png")
    _write_png(p_ov, overlay_panel(frames[k], outf[k], np.asarray(res.meshes[k]), faces=fk,
                                   mask=mk, lines=lk, index=k))
    written.append(p_ov)
    for p in written:
        print(p)
    return 0


def comparison_grid(frame: np.ndarray, ours: np.ndarray | None, focal: float, *,
                    fit: str = "crop", pannini_d: float = 1.0,
                    zorin_barr_lambda: float = 0.5) -> np.ndarray:
    """The paper's comparison figure for one frame: input (perspective), stereographic, Pannini,
    Mercator, Zorin-Barr and ours (when given), labelled, in a 2 x 3 grid."""
    from .debug import label

    h, w = frame.shape[:2]
    tiles = [("input (perspective)", frame)]
    for m, name in (("stereographic", "stereographic"), ("pannini", f"Pannini d={pannini_d:g}"),
                    ("mercator", "Mercator"),
                    ("zorin-barr", f"Zorin-Barr lambda={zorin_barr_lambda:g}")):
        gw = B.GlobalWarp(m, h, w, fit=fit, pannini_d=pannini_d,
                          zorin_barr_lambda=zorin_barr_lambda)
        tiles.append((name, gw(frame, focal)))
    if ours is not None:
        tiles.append(("ours", ours))
    cols = 3
    rows = (len(tiles) + cols - 1) // cols
    gap = 6
    out = np.full((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), 255, np.uint8)
    for i, (name, img) in enumerate(tiles):
        r, c = divmod(i, cols)
        y, x = r * (h + gap), c * (w + gap)
        out[y:y + h, x:x + w] = img
        label(out, name, (x + 6, y + 6))
    return out


def _make_scene(synthetic, kw):
    fn = getattr(synthetic, "make_scene", None) or getattr(synthetic, "demo_scene", None)
    if fn is None:
        raise CLIError("jaxwarp.synthetic has no make_scene()")
    try:
        return fn(**kw)
    except TypeError:
        return fn()


def _demo_still_index(faces, n: int) -> int:
    """A frame with the most faces, near the middle."""
    if faces is None:
        return n // 2
    counts = [len(f or ()) for f in faces]
    best = max(counts) if counts else 0
    cands = [i for i, c in enumerate(counts) if c == best]
    return min(cands, key=lambda i: abs(i - n // 2)) if cands else n // 2


# --------------------------------------------------------------------------------------------
# info
# --------------------------------------------------------------------------------------------


def cmd_info(args) -> int:
    if V.is_image_path(args.input) and os.path.isfile(args.input):
        img = V.read_image(args.input)
        h, w = img.shape[:2]
        got = V.exif_focal_px(args.input, w, h)
        print(f"{args.input}: photo {w}x{h}")
        if got:
            print(f"focal: {got[0]:.1f} px from {got[1]}; diagonal FOV "
                  f"{fov_from_focal(got[0], h, w):.1f} deg")
        else:
            print("focal: no EXIF focal length")
        return 0
    info = V.probe(args.input)
    dw, dh = info.display_size
    print(f"{args.input}: {info.codec} {info.width}x{info.height} (display {dw}x{dh}, rotation "
          f"{info.rotation} deg), {info.frame_count} frames, {float(info.fps):.3f} fps, "
          f"{info.duration:.3f} s")
    if info.has_audio:
        print(f"audio: {info.audio_codec} {info.audio_rate} Hz, {info.audio_channels} ch, "
              f"{info.audio_duration or 0:.3f} s")
    else:
        print("audio: none")
    f35 = V.metadata_focal_35mm(info)
    if f35:
        print(f"focal: {f35:g} mm (35 mm equivalent, from metadata)")
    return 0


# --------------------------------------------------------------------------------------------
# Parser
# --------------------------------------------------------------------------------------------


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


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def add_correction_flags(c: argparse.ArgumentParser) -> None:
    """The correction flags of `correct`, shared with `batch` (focal, method, undistortion,
    output)."""
    g = c.add_argument_group("focal length (one of; photos fall back to EXIF)")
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
                   help="ours (default) or a baseline of the paper's comparisons")
    m.add_argument("--mode", choices=MODES, default="full",
                   help="ours: full (two passes, joint solve; default); sequential (streams "
                        "with --lookahead frames of latency; the steadiest streaming mode); "
                        "window (the paper's window of --past free past frames and --lookahead "
                        "future ones: it re-solves frames already shown and wobbles more); "
                        "per_frame (Shih et al. 2019)")
    m.add_argument("--past", type=int, default=8, help="window mode: past frames (default 8)")
    m.add_argument("--lookahead", type=int, default=8,
                   help="window / sequential: future frames, the latency in frames (default 8)")
    m.add_argument("--stride", type=int, default=1,
                   help="window / sequential: frames emitted per solve (default 1); S is about "
                        "S times faster, frame n + j of a run sees lookahead - j frames ahead")
    m.add_argument("--preset", default="default", help="solver preset: default or paper")
    m.add_argument("--set", type=_set_option, action="append", metavar="NAME=VALUE",
                   help="override a solver setting, e.g. --set face=8 --set rows=49")
    m.add_argument("--strength", type=float, default=1.0,
                   help="0..1: blend between no correction (0) and full correction (1)")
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
    o = c.add_argument_group("output")
    o.add_argument("--side-by-side", nargs="?", const="", default=None, metavar="PATH",
                   help="also write input | output (default OUT_side_by_side.EXT)")
    o.add_argument("--debug", metavar="DIR", help="write overlays and similarity plots to DIR")
    o.add_argument("--debug-every", type=int, default=None, metavar="N",
                   help="overlay every N-th frame (default: about 100 overlays)")
    o.add_argument("--codec", default=None, help="video encoder (default: as the input: "
                   "libx264 for H.264, libx265 for HEVC)")
    o.add_argument("--crf", type=int, default=18, help="x264/x265 quality (default 18)")
    o.add_argument("--x264-preset", default="medium", help="x264/x265 speed preset")
    o.add_argument("--fps", type=float, default=30.0, help="frame rate of image sequences")
    o.add_argument("--no-audio", action="store_true", help="drop the audio")
    o.add_argument("-q", "--quiet", action="store_true", help="no progress bar or messages")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="jaxwarp", description="Correct face distortion in wide-angle videos and "
                "photos (Lai, Shih, Liang, Yang).")
    from . import __version__

    p.add_argument("--version", action="version", version=f"jaxwarp {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    c = sub.add_parser("correct", help="correct a video, an image sequence or a photo",
                       description="Correct a video (mp4/mov/mkv, H.264/HEVC), an image sequence "
                       "(folder, glob or %04d pattern) or a photo. Audio, fps, timestamps and "
                       "rotation are kept.")
    c.add_argument("input", metavar="IN")
    c.add_argument("output", metavar="OUT")
    add_correction_flags(c)
    c.set_defaults(func=cmd_correct)

    d = sub.add_parser("demo", help="correct the built-in synthetic wide-angle clip",
                       description="Render the built-in synthetic wide-angle clip with faces, "
                       "correct it and write input, output and side-by-side videos and a "
                       "before/after image. No arguments, no network.")
    d.add_argument("--out-dir", default="jaxwarp_demo", help="where to write (default "
                   "./jaxwarp_demo)")
    d.add_argument("--frames", type=int, default=None, help="clip length (default: the scene's)")
    d.add_argument("--mode", choices=MODES, default="full")
    d.add_argument("--strength", type=float, default=1.0)
    d.add_argument("-q", "--quiet", action="store_true")
    d.set_defaults(func=cmd_demo)

    i = sub.add_parser("info", help="print a video's or photo's metadata")
    i.add_argument("input", metavar="IN")
    i.set_defaults(func=cmd_info, quiet=False)

    # `jaxwarp batch`: many videos, on this machine or a Ray cluster (jaxwarp/batch/cli.py)
    from .batch import cli as batch_cli

    batch_cli.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    if getattr(args, "set", None) is not None:
        args.set = dict(args.set)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("jaxwarp: interrupted; no output written", file=sys.stderr)
        return 130
    except (CLIError, V.VideoError) as exc:
        print(f"jaxwarp: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
