"""Face tracks followed back in time, for a clip that is seen before it is emitted.

A face is tracked from its first detection on. In the frames before it has no box: a head that
walks in through a corner, or a small or weak face that the detector finds only at a later key
frame (a weak detection waits for the next one to confirm it). Full mode solves the whole clip
jointly, so nothing stops it from knowing those boxes. ``FaceBackfill`` holds the last
``horizon`` frames back; when a track appears, its first box is followed backward through them
by the same optical flow that carries a track between detections (the median Lucas-Kanade
motion of a grid of points in the box), frame by frame, until the flow fails, the box leaves
the frame (less than ``min_inside`` of it inside) or it meets another face there. A frame
leaves the queue, with its faces, after ``horizon`` newer ones, or at ``flush()``.

The tracker is the one perception uses: the faces of a frame that nothing filled are exactly
the tracker's, and the tracker sees every frame once, in order.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._faces import box_iou
from ._frames import FlowFrame, as_rgb, lk_forward_backward
from ._track import FaceTracker, _grid_points

__all__ = ["FaceBackfill"]

Face = tuple[int, float, float, float, float]


@dataclass
class _Held:
    item: Any  # what the caller gave with the frame; it comes back with the faces
    flow: FlowFrame | None  # None: a frame the tracker did not see (no flow across it)
    faces: list[Face]


@dataclass
class FaceBackfill:
    """``push(frame, item)`` tracks the frame's faces and returns the ``(item, faces)`` pairs
    that leave the queue (at most one); ``flush()`` returns the rest, in order.

    ``skip(item)`` passes a frame whose faces the caller knows (no tracking; the backward flow
    stops at it). ``timings`` holds the last push's milliseconds: face detection and tracking
    (the backward flow included).
    """

    tracker: FaceTracker = field(default_factory=FaceTracker)
    horizon: int = 24
    max_overlap: float = 0.3
    min_inside: float = 0.25

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon, (int, np.integer)) and self.horizon >= 0):
            raise ValueError(f"horizon must be an integer >= 0, got {self.horizon!r}")
        self._queue: deque[_Held] = deque()
        self._seen: set[int] = set()
        self.filled = 0  # boxes added to earlier frames
        self.timings: dict[str, float] = {}

    def reset(self) -> None:
        """Start a new clip (the queue must have been flushed)."""
        self._queue.clear()
        self._seen.clear()
        self.filled = 0

    def push(self, frame: np.ndarray, item: Any = None) -> list[tuple[Any, list[Face]]]:
        """Track faces into the next RGB uint8 frame; the frames released."""
        rgb = as_rgb(frame)
        flow = FlowFrame.from_rgb(rgb, self.tracker.flow_side)
        faces = self.tracker._update(rgb, flow)
        self.timings = dict(self.tracker.timings)
        t0 = time.perf_counter()
        self._queue.append(_Held(item, flow, list(faces)))
        for f in faces:
            if f[0] not in self._seen:
                self._seen.add(f[0])
                self._follow_back(f)
        self.timings["tracking"] = self.timings.get("tracking", 0.0) + (time.perf_counter() - t0) * 1e3
        return self._release(self.horizon)

    def skip(self, item: Any, faces: list[Face]) -> list[tuple[Any, list[Face]]]:
        """A frame with known faces, kept in order; the frames released."""
        self._queue.append(_Held(item, None, list(faces)))
        return self._release(self.horizon)

    def flush(self) -> list[tuple[Any, list[Face]]]:
        """Every frame still held, in order."""
        return self._release(0)

    def _release(self, keep: int) -> list[tuple[Any, list[Face]]]:
        out = []
        while len(self._queue) > keep:
            h = self._queue.popleft()
            out.append((h.item, h.faces))
        return out

    def _follow_back(self, face: Face) -> None:
        """Carry a new track's first box back through the held frames by the flow."""
        q, tk = self._queue, self.tracker
        box = np.asarray(face[1:5], np.float64)
        k = len(q) - 1
        while k > 0 and q[k].flow is not None and q[k - 1].flow is not None:
            cur, prev = q[k].flow, q[k - 1]
            height, width = cur.shape
            pts = _grid_points(box, tk.flow_grid, 0.7)
            new, err = lk_forward_backward(cur, prev.flow, pts)
            moved = tk._flowed_box(box, pts, new, err, width, height)
            if moved is None:
                return
            box = moved
            x0, x1 = np.clip(box[[0, 2]], 0, width)
            y0, y1 = np.clip(box[[1, 3]], 0, height)
            w, h = box[2] - box[0], box[3] - box[1]
            if w < 2 or h < 2 or (x1 - x0) * (y1 - y0) < self.min_inside * w * h:
                return  # it entered the frame here
            clipped = np.array([[x0, y0, x1, y1]])
            if prev.faces and box_iou(clipped, np.array([f[1:5] for f in prev.faces])).max() > self.max_overlap:
                return  # another face is there
            prev.faces.append((int(face[0]), float(x0), float(y0), float(x1), float(y1)))
            self.filled += 1
            k -= 1
