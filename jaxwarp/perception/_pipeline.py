"""The perception stage: faces, subject mask and lines of each frame, streaming or per clip."""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ._frames import FlowFrame, as_rgb, lk_forward_backward
from ._lines import LineTracker
from ._segment import SubjectSegmenter
from ._track import FaceTracker

__all__ = ["Observation", "Perception", "perceive", "enlarge_box", "face_region"]

Face = tuple[int, float, float, float, float]


@dataclass
class Observation:
    """What perception saw in one frame.

    ``faces``: ``(track_id, x0, y0, x1, y1)`` detector-style boxes (not enlarged); ``mask``: the
    (H, W) bool subject mask; ``lines``: (L, 4) segments x0, y0, x1, y1 outside the face regions;
    ``face_region``: the (H, W) bool union of the ``box_scale``-enlarged face boxes, intersected
    with the mask (the paper's face regions); ``line_ids``: the (L,) track ids of ``lines``.
    """

    faces: list[Face]
    mask: np.ndarray
    lines: np.ndarray
    face_region: np.ndarray | None = None
    line_ids: np.ndarray | None = None


def enlarge_box(box: Sequence[float], factor: float = 2.0) -> tuple[float, float, float, float]:
    """A box (x0, y0, x1, y1) scaled by ``factor`` about its centre."""
    x0, y0, x1, y1 = (float(v) for v in box[-4:])
    cx, cy, hw, hh = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) * factor / 2, (y1 - y0) * factor / 2
    return cx - hw, cy - hh, cx + hw, cy + hh


def face_region(faces: Sequence, mask: np.ndarray, factor: float = 2.0) -> np.ndarray:
    """Union of the ``factor``-enlarged face boxes, intersected with the subject mask (H, W) bool.

    A pixel (i, j) is in a box when its centre (j + 0.5, i + 0.5) is.
    """
    mask = np.asarray(mask, bool)
    height, width = mask.shape
    boxes = np.zeros((height, width), bool)
    for f in faces:
        x0, y0, x1, y1 = enlarge_box(f, factor)
        j0, j1 = max(0, int(np.ceil(x0 - 0.5))), min(width, int(np.ceil(x1 - 0.5)))
        i0, i1 = max(0, int(np.ceil(y0 - 0.5))), min(height, int(np.ceil(y1 - 0.5)))
        if j1 > j0 and i1 > i0:
            boxes[i0:i1, j0:j1] = True
    return boxes & mask


@dataclass
class Perception:
    """Stateful, streaming perception: ``process(frame)`` -> :class:`Observation`, one frame at a time.

    Faces are tracked first; the segmenter uses their boxes for its crop pass; lines are tracked
    outside the face regions (``box_scale``-enlarged face box ∩ mask). ``timings`` holds the last
    frame's milliseconds per stage (face detection, face tracking, segmentation, lines).
    """

    face_tracker: FaceTracker = field(default_factory=FaceTracker)
    segmenter: SubjectSegmenter = field(default_factory=SubjectSegmenter)
    line_tracker: LineTracker = field(default_factory=LineTracker)
    box_scale: float = 2.0
    flow_side: int = 640
    timings: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._prev: FlowFrame | None = None

    @property
    def window(self) -> int | None:
        """The frames before a frame that its lines depend on (``LineTracker.window``): a
        Perception started that many frames early, on a multiple of the detection periods,
        gives the lines of one that has run from the clip's first frame. Faces have no such
        bound (a track lives while detections match it); they settle within a few detections.
        None for a line tracker without merging (see ``LineTracker.window``)."""
        return self.line_tracker.window

    def reset(self) -> None:
        """Start a new clip."""
        self._prev = None
        self.face_tracker.reset()
        self.segmenter.reset()
        self.line_tracker.reset()

    def process(self, frame: np.ndarray) -> Observation:
        """Perceive the next RGB uint8 frame of the clip."""
        t0 = time.perf_counter()
        rgb = as_rgb(frame)
        flow = FlowFrame.from_rgb(rgb, self.flow_side)
        ft, lt = self.face_tracker, self.line_tracker
        flowed_faces = flowed_lines = None
        lk_ms = 0.0
        prev = self._prev
        if prev is not None and prev.shape == flow.shape and ft._prev is prev and lt._prev is prev:
            # One forward-backward LK pass for the face grids and the line end points together.
            pf, pl = ft._flow_points(), lt._flow_points()
            if len(pf) + len(pl):
                tl = time.perf_counter()
                new, err = lk_forward_backward(prev, flow, np.concatenate([pf, pl]))
                lk_ms = (time.perf_counter() - tl) * 1e3
                flowed_faces, flowed_lines = (new[: len(pf)], err[: len(pf)]), (new[len(pf):], err[len(pf):])
        # The shared LK pass is split between faces and lines by their point counts.
        n_f, n_l = (len(flowed_faces[0]), len(flowed_lines[0])) if flowed_faces else (0, 0)
        lk_faces = lk_ms * n_f / max(n_f + n_l, 1)
        t0b = time.perf_counter()
        faces = ft._update(rgb, flow, flowed_faces)
        t1 = time.perf_counter()
        mask = self.segmenter.update(rgb, faces)
        region = face_region(faces, mask, self.box_scale)
        t2 = time.perf_counter()
        lines = lt._update(flow, region, flowed_lines)
        t3 = time.perf_counter()
        self._prev = flow
        det = ft.timings.get("detection", 0.0)
        prep = (t0b - t0) * 1e3 - lk_ms  # frame checks, grey conversion and downscaling
        self.timings = {
            "face_detection": det,
            "face_tracking": (t1 - t0b) * 1e3 - det + lk_faces + prep,
            "segmentation": (t2 - t1) * 1e3,
            "lines": (t3 - t2) * 1e3 + (lk_ms - lk_faces),
        }
        return Observation(faces, mask, lines, region, self.line_tracker.ids.copy())


def perceive(
    frames: Iterable[np.ndarray] | np.ndarray, perception: Perception | None = None
) -> tuple[list[list[Face]], np.ndarray, list[np.ndarray]]:
    """Perceive a whole clip: (faces per frame, masks (N, H, W) bool, lines per frame (L, 4)).

    A fresh :class:`Perception` is used unless one is given. An empty clip gives ``([], (0, 0, 0)
    masks, [])``.
    """
    p = perception if perception is not None else Perception()
    faces: list[list[Face]] = []
    masks: list[np.ndarray] = []
    lines: list[np.ndarray] = []
    for frame in frames:
        obs = p.process(frame)
        faces.append(obs.faces)
        masks.append(obs.mask)
        lines.append(obs.lines)
    if not masks:
        return [], np.zeros((0, 0, 0), bool), []
    return faces, np.stack(masks), lines
