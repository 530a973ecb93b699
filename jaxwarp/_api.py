"""`correct_video` and `correct_image`: argument checks and the pipeline glue.

frames -> perception (only for what is not given) -> per-frame energy data -> solve -> render.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._config import Config, make_config
from .energy import FrameData, frame_data, validate_boxes
from .solve import MODES, check_stride, solve_meshes

__all__ = ["CorrectionResult", "correct_video", "correct_image", "check_frames", "check_focal"]


@dataclass
class CorrectionResult:
    """What `correct_video` returns.

    Attributes:
        frames: (N, H, W, 3) uint8 RGB, the corrected video, the same size as the input.
        meshes: (N, rows, cols, 2) float, the output position (x, y) of every vertex of `grid`.
        grid: (rows, cols, 2), the uniform source grid: vertex (r, c) at (c W/(cols-1), r H/(rows-1)).
        converged: whether every solve met its tolerance (a warning is raised when not).
        error_px: (N,) the estimated largest vertex error of the solve behind each frame.
        similarity: track_id -> (N, 4) the face's (a, b, t_x, t_y) (Eq. face_affine), NaN where
            the face is absent.
        faces, lines: the per-frame faces and line segments used (given or detected).
        config: the resolved `Config`.
    """

    frames: np.ndarray
    meshes: np.ndarray
    grid: np.ndarray
    converged: bool
    error_px: np.ndarray
    similarity: dict
    faces: list
    lines: list
    config: Config

    @property
    def image(self) -> np.ndarray:
        """The first (for `correct_image`: the only) corrected frame."""
        return self.frames[0]


def check_frames(frames) -> np.ndarray:
    """Frames as an (N, H, W, 3) uint8 array, or a clear error."""
    if isinstance(frames, np.ndarray):
        arr = frames
    else:
        try:
            seq = list(frames)
        except TypeError:
            raise TypeError(f"frames must be an (N, H, W, 3) uint8 array or a sequence of "
                            f"(H, W, 3) uint8 frames, got {type(frames).__name__}") from None
        if not seq:
            raise ValueError("frames is empty: need at least one frame")
        shapes = {np.shape(f) for f in seq}
        if len(shapes) != 1:
            raise ValueError(f"all frames must have the same shape, got {sorted(shapes)}")
        arr = np.stack([np.asarray(f) for f in seq])
    if arr.ndim != 4 or arr.shape[-1] != 3:
        raise ValueError(f"frames must be (N, H, W, 3) RGB, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError("frames is empty: need at least one frame (N = 0)")
    if arr.dtype != np.uint8:
        raise TypeError(f"frames must be uint8, got {arr.dtype}")
    if arr.shape[1] < 2 or arr.shape[2] < 2:
        raise ValueError(f"frames must be at least 2x2 pixels, got {arr.shape[2]}x{arr.shape[1]}")
    return arr


def check_focal(focal, n: int) -> np.ndarray:
    """Focal as N floats > 0, from one float or N of them."""
    f = np.asarray(focal, dtype=np.float64)
    if f.ndim == 0:
        f = np.full(n, float(f))
    elif f.shape != (n,):
        raise ValueError(f"focal must be one float or {n} floats (one per frame), got shape "
                         f"{f.shape}")
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        bad = f[~(np.isfinite(f) & (f > 0))][0]
        raise ValueError(f"focal must be finite and > 0 pixels, got {bad!r}")
    return f


def _check_per_frame(name, value, n):
    if value is None:
        return None
    if len(value) != n:
        raise ValueError(f"{name} must have one entry per frame: {n} frames, got {len(value)}")
    return value


def _check_lines(segments, i: int) -> np.ndarray:
    a = np.asarray(segments, dtype=np.float64)
    if a.size == 0:
        return np.zeros((0, 4))
    if a.shape[-1] != 4:
        raise ValueError(f"lines in frame {i} must be (L, 4) segments x0, y0, x1, y1, got shape "
                         f"{a.shape}")
    a = a.reshape(-1, 4)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"lines in frame {i} have non-finite coordinates")
    return a


def _perceive(frames, faces, masks, lines, cfg):
    """Run the perception stages for whatever the caller did not give (streaming, in order)."""
    if faces is not None and masks is not None and lines is not None:
        return faces, masks, lines
    from . import perception  # heavy (ONNX sessions): only when needed

    if faces is None and masks is None and lines is None:
        pipe = perception.Perception(box_scale=cfg.face_expand)
        obs = [pipe.process(f) for f in frames]
        return ([o.faces for o in obs], np.stack([o.mask for o in obs]),
                [np.asarray(o.lines, np.float64).reshape(-1, 4) for o in obs])
    if faces is None:
        tracker = perception.FaceTracker()
        faces = [tracker.update(f) for f in frames]
    if masks is None:
        seg = perception.SubjectSegmenter()
        masks = np.stack([seg.update(f, faces=fc) for f, fc in zip(frames, faces)])
    if lines is None:
        lt = perception.LineTracker()
        lines = []
        for f, fc, m in zip(frames, faces, masks):
            excl = perception.face_region(fc, m, cfg.face_expand)
            lines.append(np.asarray(lt.update(f, exclude=excl), dtype=np.float64).reshape(-1, 4))
    return faces, masks, lines


def correct_video(frames, focal, *, faces=None, masks=None, lines=None, mode="full", past=8,
                  lookahead=8, preset="default", stride=1, **overrides) -> CorrectionResult:
    """Correct the face distortion of a wide-angle video.

    Args:
        frames: (N, H, W, 3) uint8 RGB, or a sequence of such frames.
        focal: focal length in px of the perspective input: one float, or N floats (zoom).
        faces: None (detect and track) or N lists of `(track_id, x0, y0, x1, y1)` boxes.
        masks: None (segment) or (N, H, W) bool subject masks.
        lines: None (detect and track) or N float arrays (L, 4) of segments `x0, y0, x1, y1`.
        mode: "full", "window", "sequential" or "per_frame" (see `jaxwarp.solve`).
        past, lookahead: the window's P and K (sequential uses K only).
        stride: window and sequential modes: frames emitted per solve (1 to lookahead + 1). S > 1
            is about S times faster; frame n + j of a run sees lookahead - j frames ahead.
        preset: "default" or "paper"; `overrides` set single `Config` fields (weights, rows, cols).
    """
    from .render import render_frame

    frames = check_frames(frames)
    n, H, W = frames.shape[:3]
    focals = check_focal(focal, n)
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    for name, v in (("past", past), ("lookahead", lookahead)):
        if int(v) != v or v < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
    check_stride(stride, mode, lookahead)  # before perception runs
    cfg = make_config(preset, height=H, width=W, **overrides)
    faces = _check_per_frame("faces", faces, n)
    lines = _check_per_frame("lines", lines, n)
    if faces is not None:
        faces = [validate_boxes(f, H, W, where=f" in frame {i}") for i, f in enumerate(faces)]
    if masks is not None:
        masks = np.asarray(masks)
        if masks.shape != (n, H, W):
            raise ValueError(f"masks must be (N, H, W) = {(n, H, W)}, got {masks.shape}")
        masks = masks.astype(bool)
    if lines is not None:
        lines = [_check_lines(l, i) for i, l in enumerate(lines)]
    faces, masks, lines = _perceive(frames, faces, masks, lines, cfg)
    data: list[FrameData] = [
        frame_data(cfg, focals[i], faces[i], masks[i], lines[i]) for i in range(n)
    ]
    sol = solve_meshes(cfg, data, mode=mode, past=past, lookahead=lookahead, stride=stride)
    out = np.stack([render_frame(frames[i], sol.meshes[i]) for i in range(n)])
    return CorrectionResult(
        frames=out, meshes=sol.meshes, grid=sol.grid, converged=sol.converged,
        error_px=sol.error_px, similarity=sol.similarity, faces=faces, lines=lines, config=cfg,
    )


def correct_image(image, focal, faces=None, masks=None, lines=None, preset="default",
                  **overrides) -> CorrectionResult:
    """The single-photo form of `correct_video`: `result.image` is the corrected photo."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[-1] != 3:
        raise ValueError(f"image must be (H, W, 3) RGB, got shape {image.shape}")
    if np.ndim(focal) != 0:
        raise ValueError("focal of a single image must be one float")
    if masks is not None:
        masks = np.asarray(masks)[None]
    return correct_video(
        image[None], focal, faces=None if faces is None else [faces], masks=masks,
        lines=None if lines is None else [lines], mode="full", preset=preset, **overrides,
    )
