"""Line tracking: LSD segments outside the face regions, end points tracked with pyramidal LK.

As in the paper, both end points of every segment are tracked forward and backward; a segment is
kept while both forward-backward errors are within ``max_fb_error`` (2 px) and its orientation
changes by at most ``max_angle_change`` (1 degree) between adjacent frames, and dropped
otherwise. New segments are detected every ``detect_every`` frames, on a grey image downscaled
so its longer side is at most ``detect_side``, and added where they do not duplicate a tracked
one.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ._frames import FlowFrame, as_rgb, lk_forward_backward

__all__ = ["LineTracker", "split_outside"]


def _angles(seg: np.ndarray) -> np.ndarray:
    """Undirected orientation of segments (N, 4) in radians, in [0, pi)."""
    return np.mod(np.arctan2(seg[:, 3] - seg[:, 1], seg[:, 2] - seg[:, 0]), np.pi)


def _lengths(seg: np.ndarray) -> np.ndarray:
    return np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])


def split_outside(seg: np.ndarray, exclude: np.ndarray | None, min_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Cut segments (N, 4) where they cross ``exclude`` (H, W) bool and keep the outside pieces.

    Returns the pieces (M, 4) at least ``min_length`` long and, for each, the index of the segment
    it came from. Segments are sampled every half pixel or closer; a piece ends at the last sample
    before the excluded region.
    """
    seg = np.asarray(seg, np.float64).reshape(-1, 4)
    if exclude is None or len(seg) == 0 or not exclude.any():
        keep = _lengths(seg) >= min_length
        return seg[keep], np.nonzero(keep)[0]
    height, width = exclude.shape
    n = np.ceil(2.0 * _lengths(seg)).astype(np.int64) + 2
    owner = np.repeat(np.arange(len(seg)), n)
    start = np.concatenate([[0], np.cumsum(n)[:-1]])
    t = (np.arange(owner.size) - start[owner]) / np.maximum(n[owner] - 1, 1)
    xs = seg[owner, 0] + (seg[owner, 2] - seg[owner, 0]) * t
    ys = seg[owner, 1] + (seg[owner, 3] - seg[owner, 1]) * t
    ix = np.clip(np.floor(xs).astype(np.int64), 0, width - 1)
    iy = np.clip(np.floor(ys).astype(np.int64), 0, height - 1)
    bad = exclude[iy, ix]
    hit = np.bincount(owner, weights=bad, minlength=len(seg)) > 0
    clean = ~hit & (_lengths(seg) >= min_length)
    pieces: list[np.ndarray] = [seg[clean]]
    parents: list[np.ndarray] = [np.nonzero(clean)[0]]
    for k in np.nonzero(hit)[0]:
        sl = slice(start[k], start[k] + n[k])
        good = ~bad[sl]
        edges = np.diff(np.concatenate([[0], good.astype(np.int8), [0]]))
        a, b = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
        if len(a) == 0:
            continue
        p = np.stack([xs[sl][a], ys[sl][a], xs[sl][b], ys[sl][b]], axis=1)
        p = p[_lengths(p) >= min_length]
        pieces.append(p)
        parents.append(np.full(len(p), k, np.int64))
    return np.concatenate(pieces).reshape(-1, 4), np.concatenate(parents).astype(np.int64)


@dataclass
class LineTracker:
    """Streaming line tracker; ``update(frame, exclude=None)`` returns segments (L, 4).

    Rows are x0, y0, x1, y1 in frame pixels. ``min_length`` (pixels; default 4 % of the frame's
    shorter side) is the shortest segment kept. ``ids`` after an update holds each returned
    segment's track id, stable while the segment is tracked. ``detector`` is ``"lsd"``
    (``cv2.createLineSegmentDetector``) or ``"fld"`` (``cv2.ximgproc`` FastLineDetector).
    """

    min_length: float | None = None
    detect_every: int = 3
    detect_side: int = 640
    max_fb_error: float = 2.0
    max_angle_change: float = 1.0
    max_lines: int = 300
    detector: str = "lsd"
    duplicate_distance: float = 3.0
    duplicate_angle: float = 3.0

    def __post_init__(self) -> None:
        if self.detector not in ("lsd", "fld"):
            raise ValueError(f"detector must be 'lsd' or 'fld', got {self.detector!r}")
        self._det = None
        self.reset()

    def reset(self) -> None:
        """Forget all tracked segments (ids keep increasing)."""
        self.lines = np.zeros((0, 4))
        self.ids = np.zeros(0, np.int64)
        self._prev: FlowFrame | None = None
        self._frame = -1
        self._last_detect = -(10**9)
        if not hasattr(self, "_next_id"):
            self._next_id = 0

    def min_length_for(self, height: int, width: int) -> float:
        """The shortest segment kept in a frame of this size, in pixels."""
        return float(self.min_length) if self.min_length is not None else 0.04 * min(height, width)

    # -- public --------------------------------------------------------------------------------
    def update(self, frame: np.ndarray, exclude: np.ndarray | None = None) -> np.ndarray:
        """Track lines into the next RGB uint8 frame, keeping them outside ``exclude``."""
        rgb = as_rgb(frame)
        return self._update(FlowFrame.from_rgb(rgb, self.detect_side), exclude)

    def detect(self, gray: np.ndarray) -> np.ndarray:
        """Detect segments (N, 4) in a grey uint8 image, in its pixel coordinates (jaxwarp's)."""
        height, width = gray.shape[:2]
        s = min(1.0, self.detect_side / max(height, width))
        small = gray if s == 1.0 else cv2.resize(gray, (max(1, round(width * s)), max(1, round(height * s))),
                                                 interpolation=cv2.INTER_AREA)
        seg = self._detect_small(small)
        sx, sy = width / small.shape[1], height / small.shape[0]
        return seg * np.array([sx, sy, sx, sy])

    # -- internals -----------------------------------------------------------------------------
    def _flow_points(self) -> np.ndarray:
        """The points ``_update`` tracks from the previous frame: every segment's end points."""
        return self.lines.reshape(-1, 2)

    def _detect_flow(self, flow: FlowFrame) -> np.ndarray:
        """LSD on the frame, reusing its downscaled grey image when the sizes agree."""
        if flow.side != self.detect_side:
            return self.detect(flow.gray)
        seg = self._detect_small(flow.small)
        sx, sy = flow.scale
        return seg / np.array([sx, sy, sx, sy])

    def _detect_small(self, small: np.ndarray) -> np.ndarray:
        if self._det is None:
            if self.detector == "lsd":
                self._det = cv2.createLineSegmentDetector()
            else:
                self._det = cv2.ximgproc.createFastLineDetector()
        out = self._det.detect(small)
        seg = out[0] if self.detector == "lsd" else out
        if seg is None:
            return np.zeros((0, 4))
        return np.asarray(seg, np.float64).reshape(-1, 4) + 0.5  # OpenCV pixel centres -> jaxwarp

    def _update(self, flow: FlowFrame, exclude: np.ndarray | None, flowed: tuple | None = None) -> np.ndarray:
        """One step; ``flowed`` is LK's (points, errors) for ``_flow_points()``, if already run."""
        height, width = flow.shape
        if exclude is not None:
            exclude = np.asarray(exclude, bool)
            if exclude.shape != (height, width):
                raise ValueError(f"exclude must be ({height}, {width}) bool, got {exclude.shape}")
        if self._prev is not None and self._prev.shape != flow.shape:
            self.reset()
        self._frame += 1
        min_len = self.min_length_for(height, width)
        if self._prev is not None and len(self.lines):
            self._track(self._prev, flow, min_len, flowed)
        self._prev = flow
        lines, ids = self.lines, self.ids
        if len(lines) and exclude is not None:
            lines, parent = split_outside(lines, exclude, min_len)
            ids = self._split_ids(ids, parent)
        if self._frame - self._last_detect >= self.detect_every:
            self._last_detect = self._frame
            new, _ = split_outside(self._detect_flow(flow), exclude, min_len)
            new = self._novel(new, lines)
            room = max(0, self.max_lines - len(lines))
            if len(new) > room:
                new = new[np.argsort(-_lengths(new), kind="stable")[:room]]
            lines = np.concatenate([lines, new]) if len(lines) else new
            ids = np.concatenate([ids, np.arange(self._next_id, self._next_id + len(new))])
            self._next_id += len(new)
        self.lines, self.ids = lines.reshape(-1, 4), ids.astype(np.int64)
        return self.lines.copy()

    def _split_ids(self, ids: np.ndarray, parent: np.ndarray) -> np.ndarray:
        """Ids for split pieces: the first piece of a segment keeps its id, others get new ones."""
        out = ids[parent].copy()
        seen: set[int] = set()
        for k, p in enumerate(parent):
            if p in seen:
                out[k] = self._next_id
                self._next_id += 1
            seen.add(int(p))
        return out

    def _track(self, prev: FlowFrame, cur: FlowFrame, min_len: float, flowed: tuple | None = None) -> None:
        """Move end points with forward-backward LK; drop unreliable or rotated segments."""
        height, width = cur.shape
        new, err = flowed if flowed is not None else lk_forward_backward(prev, cur, self._flow_points())
        new = new.reshape(-1, 4).astype(np.float64)
        err = err.reshape(-1, 2)
        dang = np.abs(_angles(new) - _angles(self.lines))
        dang = np.degrees(np.minimum(dang, np.pi - dang))
        inside = (new[:, [0, 2]] >= 0).all(1) & (new[:, [0, 2]] <= width).all(1)
        inside &= (new[:, [1, 3]] >= 0).all(1) & (new[:, [1, 3]] <= height).all(1)
        keep = (err <= self.max_fb_error).all(1) & (dang <= self.max_angle_change) & inside
        keep &= _lengths(new) >= min_len
        self.lines, self.ids = new[keep], self.ids[keep]

    def _novel(self, new: np.ndarray, old: np.ndarray) -> np.ndarray:
        """The detected segments that do not lie on an already tracked segment."""
        if len(new) == 0 or len(old) == 0:
            return new
        a_new, a_old = _angles(new), _angles(old)
        dang = np.abs(a_new[:, None] - a_old[None, :])
        dang = np.degrees(np.minimum(dang, np.pi - dang))
        # Distance of each new midpoint from each old line, and overlap along the old direction.
        mid = (new[:, :2] + new[:, 2:]) / 2
        p0, d = old[:, :2], old[:, 2:] - old[:, :2]
        length = np.maximum(np.linalg.norm(d, axis=1), 1e-9)
        u = d / length[:, None]
        rel = mid[:, None, :] - p0[None, :, :]
        along = (rel * u[None]).sum(-1)
        perp = np.abs(rel[..., 0] * u[None, :, 1] - rel[..., 1] * u[None, :, 0])
        dup = (dang <= self.duplicate_angle) & (perp <= self.duplicate_distance)
        dup &= (along >= -0.25 * length[None]) & (along <= 1.25 * length[None])
        return new[~dup.any(1)]
