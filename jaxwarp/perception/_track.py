"""Face tracking: detections on key frames, Lucas-Kanade flow in between (the paper's tracker).

Optical flow predicts where each face is in the next frame; detections are matched to the
predicted boxes so a ``track_id`` stays with one person, and an unmatched detection starts a new
id. A face the detector misses is carried by the flow (or, where the flow fails, by its last
velocity) until it has been unseen for ``max_unseen`` frames. A track ends when its box leaves
the frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ._faces import FaceDetector, box_iou
from ._frames import FlowFrame, as_rgb, lk_forward_backward

__all__ = ["FaceTracker", "FaceTrack"]

Face = tuple[int, float, float, float, float]


@dataclass
class FaceTrack:
    """One tracked face: its id, current box (may reach past the frame) and bookkeeping."""

    track_id: int
    box: np.ndarray  # (4,) x0, y0, x1, y1
    score: float
    last_seen: int  # frame index of the last matched detection
    hits: int = 1  # matched detections
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(4))  # box change per frame
    flow_ok: bool = True


def _grid_points(box: np.ndarray, n: int, shrink: float) -> np.ndarray:
    """An n x n grid of points inside the box shrunk about its centre by ``shrink``."""
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    hw, hh = (box[2] - box[0]) * shrink / 2, (box[3] - box[1]) * shrink / 2
    gx, gy = np.meshgrid(np.linspace(cx - hw, cx + hw, n), np.linspace(cy - hh, cy + hh, n))
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


@dataclass
class FaceTracker:
    """Streaming face tracker; ``update(frame)`` returns ``[(track_id, x0, y0, x1, y1), ...]``.

    Boxes are detector-style (not enlarged), in frame pixels, clipped to the frame. The detector
    runs every ``detect_every`` frames, and every ``recheck_every`` frames while a track is
    uncertain (new, unmatched at the last detection, or lost by the flow) or a weak detection
    waits for confirmation. Detections of score >= ``new_threshold`` start tracks (confirmed by
    the next detection); weaker ones (>= the detector's threshold) confirm existing tracks, and
    start a track when the next detection finds them again at the same place.
    """

    detector: FaceDetector = field(default_factory=lambda: FaceDetector(threshold=0.3, min_face=16, max_scale=1.25))
    detect_every: int = 8
    recheck_every: int = 3
    new_threshold: float = 0.5
    max_unseen: int = 15
    match_iou: float = 0.25
    min_inside: float = 0.25
    flow_grid: int = 6
    max_fb_error: float = 1.0
    flow_side: int = 640

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget all tracks (ids keep increasing)."""
        self.tracks: list[FaceTrack] = []
        self._candidates = np.zeros((0, 5))  # weak unmatched detections of the last detection
        self._prev: FlowFrame | None = None
        self._shape: tuple[int, int] | None = None
        self._frame = -1
        self._last_detect = -(10**9)
        if not hasattr(self, "_next_id"):
            self._next_id = 0
        self.detected_last = False  # whether the last update ran the detector
        self.timings: dict[str, float] = {}  # the last update's milliseconds: detection, tracking

    # -- public --------------------------------------------------------------------------------
    def update(self, frame: np.ndarray) -> list[Face]:
        """Track faces into the next RGB uint8 frame."""
        rgb = as_rgb(frame)
        return self._update(rgb, FlowFrame.from_rgb(rgb, self.flow_side))

    # -- internals -----------------------------------------------------------------------------
    def _flow_points(self) -> np.ndarray:
        """The points ``_update`` tracks from the previous frame: a grid in every track's box,
        then in every weak candidate's."""
        boxes = [t.box for t in self.tracks] + list(self._candidates[:, :4])
        if not boxes:
            return np.zeros((0, 2))
        return np.concatenate([_grid_points(b, self.flow_grid, 0.7) for b in boxes])

    def _update(self, rgb: np.ndarray, flow: FlowFrame, flowed: tuple | None = None) -> list[Face]:
        """One step; ``flowed`` is LK's (points, errors) for ``_flow_points()``, if already run."""
        t0 = time.perf_counter()
        det_ms = 0.0
        height, width = rgb.shape[:2]
        if self._shape != (height, width):  # a new stream: start over (ids keep increasing)
            self.tracks, self._prev, self._shape = [], None, (height, width)
            self._candidates = np.zeros((0, 5))
            self._last_detect = -(10**9)
        self._frame += 1
        if self._prev is not None and (self.tracks or len(self._candidates)):
            self._propagate(self._prev, flow, flowed)
        self._prev = flow
        self.detected_last = self._need_detection()
        if self.detected_last:
            self._last_detect = self._frame
            td = time.perf_counter()
            dets = self.detector.detect(rgb)
            det_ms = (time.perf_counter() - td) * 1e3
            self._associate(dets)
        self._prune(height, width)
        faces = self.faces()
        self.timings = {"detection": det_ms, "tracking": (time.perf_counter() - t0) * 1e3 - det_ms}
        return faces

    def faces(self) -> list[Face]:
        """The current tracks as (track_id, x0, y0, x1, y1), clipped to the frame."""
        if self._shape is None:
            return []
        height, width = self._shape
        out: list[Face] = []
        for t in self.tracks:
            x0, x1 = np.clip(t.box[[0, 2]], 0, width)
            y0, y1 = np.clip(t.box[[1, 3]], 0, height)
            if x1 - x0 >= 1 and y1 - y0 >= 1:
                out.append((t.track_id, float(x0), float(y0), float(x1), float(y1)))
        return out

    def _need_detection(self) -> bool:
        since = self._frame - self._last_detect
        if since >= self.detect_every:
            return True
        uncertain = len(self._candidates) > 0 or any(
            t.hits < 2 or t.last_seen != self._last_detect or not t.flow_ok for t in self.tracks
        )
        return uncertain and since >= self.recheck_every

    def _propagate(self, prev: FlowFrame, cur: FlowFrame, flowed: tuple | None = None) -> None:
        """Move every box with the median LK flow of a point grid (and the median scale change).

        A weak candidate moves the same way (so the next detection finds it where the face has
        gone); where its flow fails it stays."""
        n = self.flow_grid
        pts = self._flow_points()
        new, err = flowed if flowed is not None else lk_forward_backward(prev, cur, pts)
        height, width = cur.shape
        for k, t in enumerate(self.tracks):
            sl = slice(k * n * n, (k + 1) * n * n)
            old = t.box.copy()
            box = self._flowed_box(old, pts[sl], new[sl], err[sl], width, height)
            if box is not None:
                t.box = box
                t.velocity = 0.5 * t.velocity + 0.5 * (t.box - old)
                t.flow_ok = True
            else:
                t.box = old + t.velocity
                t.flow_ok = False
        base = len(self.tracks) * n * n
        for k in range(len(self._candidates)):
            sl = slice(base + k * n * n, base + (k + 1) * n * n)
            box = self._flowed_box(self._candidates[k, :4], pts[sl], new[sl], err[sl], width, height)
            if box is not None:
                self._candidates[k, :4] = box

    def _flowed_box(self, old, p0, p1, e, width: int, height: int) -> np.ndarray | None:
        """The box moved by the median flow of its good grid points, or None where too few are
        good (outside the frame, or over the forward-backward error limit)."""
        n = self.flow_grid
        inside = (p0[:, 0] >= 0) & (p0[:, 0] < width) & (p0[:, 1] >= 0) & (p0[:, 1] < height)
        finite = np.isfinite(e)
        limit = self.max_fb_error
        if finite.any():  # adapt to the face's texture, within [1, 3] x max_fb_error
            limit = float(np.clip(1.5 * np.median(e[finite]), self.max_fb_error, 3 * self.max_fb_error))
        good = inside & finite & (e <= limit)
        if good.sum() < max(4, (n * n) // 4):
            return None
        d = np.median(p1[good] - p0[good], axis=0)
        scale = self._median_scale(p0[good], p1[good])
        cx, cy = (old[0] + old[2]) / 2 + d[0], (old[1] + old[3]) / 2 + d[1]
        hw, hh = (old[2] - old[0]) * scale / 2, (old[3] - old[1]) * scale / 2
        return np.array([cx - hw, cy - hh, cx + hw, cy + hh])

    @staticmethod
    def _median_scale(p0: np.ndarray, p1: np.ndarray) -> float:
        """Median ratio of pairwise point distances after/before (clamped to +-10 %)."""
        if len(p0) < 2:
            return 1.0
        i, j = np.triu_indices(len(p0), 1)
        d0 = np.linalg.norm(p0[i] - p0[j], axis=1)
        d1 = np.linalg.norm(p1[i] - p1[j], axis=1)
        ok = d0 > 1e-3
        if not ok.any():
            return 1.0
        return float(np.clip(np.median(d1[ok] / d0[ok]), 0.9, 1.1))

    def _associate(self, dets: np.ndarray) -> None:
        """Match detections to tracks greedily by IoU (then by centre distance); start new tracks."""
        free_t = list(range(len(self.tracks)))
        free_d = list(range(len(dets)))
        pairs: list[tuple[int, int]] = []
        if self.tracks and len(dets):
            tb = np.stack([t.box for t in self.tracks])
            iou = box_iou(tb, dets[:, :4])
            tc = (tb[:, :2] + tb[:, 2:]) / 2
            dc = (dets[:, :2] + dets[:, 2:4]) / 2
            size = np.maximum(tb[:, 2] - tb[:, 0], tb[:, 3] - tb[:, 1])
            dist = np.linalg.norm(tc[:, None] - dc[None], axis=2) / np.maximum(size[:, None], 1.0)
            # A centre within half a face of the prediction also counts, ranked below any IoU.
            affinity = np.where(iou >= self.match_iou, 1.0 + iou, np.where(dist < 0.5, 1.0 - dist, 0.0))
            for flat in np.argsort(-affinity, axis=None):
                ti, di = np.unravel_index(flat, affinity.shape)
                if affinity[ti, di] <= 0:
                    break
                if ti in free_t and di in free_d:
                    pairs.append((int(ti), int(di)))
                    free_t.remove(ti)
                    free_d.remove(di)
        for ti, di in pairs:
            t = self.tracks[ti]
            box = dets[di, :4].astype(np.float64)
            t.box, t.score = box, float(dets[di, 4])
            t.last_seen, t.hits, t.flow_ok = self._frame, t.hits + 1, True
        weak = []
        for di in free_d:
            box, score = dets[di, :4].astype(np.float64), float(dets[di, 4])
            again = self._seen_before(box)
            if score >= self.new_threshold or again:
                # A weak face seen twice in a row is as sure as a strong one confirmed.
                self.tracks.append(FaceTrack(self._next_id, box, score, self._frame, hits=2 if again else 1))
                self._next_id += 1
            else:
                weak.append(dets[di])
        self._candidates = np.array(weak, np.float64).reshape(-1, 5)

    def _seen_before(self, box: np.ndarray) -> bool:
        """Whether a weak detection of the last detection lies where ``box`` is: IoU >=
        ``match_iou``, or centres within half a face (a face that moved since, as in
        ``_associate``)."""
        c = self._candidates
        if not len(c):
            return False
        if box_iou(box[None], c[:, :4]).max() >= self.match_iou:
            return True
        size = np.maximum(c[:, 2] - c[:, 0], c[:, 3] - c[:, 1])
        dist = np.linalg.norm((c[:, :2] + c[:, 2:4]) / 2 - (box[:2] + box[2:]) / 2, axis=1)
        return bool((dist < 0.5 * np.maximum(size, 1.0)).any())

    def _prune(self, height: int, width: int) -> None:
        """Drop tracks that left the frame, went unseen too long, failed confirmation or duplicate."""
        keep: list[FaceTrack] = []
        for t in self.tracks:
            w, h = t.box[2] - t.box[0], t.box[3] - t.box[1]
            if w < 2 or h < 2:
                continue
            ix = max(0.0, min(t.box[2], width) - max(t.box[0], 0.0))
            iy = max(0.0, min(t.box[3], height) - max(t.box[1], 0.0))
            if ix * iy < self.min_inside * w * h:
                continue  # left the frame
            if self._frame - t.last_seen > self.max_unseen:
                continue  # unseen too long
            if t.hits < 2 and self.detected_last and t.last_seen != self._frame:
                continue  # a new track that the next detection did not confirm
            keep.append(t)
        # Two tracks on one face: keep the older id.
        keep.sort(key=lambda t: t.track_id)
        out: list[FaceTrack] = []
        for t in keep:
            if out and box_iou(t.box[None], np.stack([o.box for o in out])).max() > 0.6:
                continue
            out.append(t)
        self.tracks = out
