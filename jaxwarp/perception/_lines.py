"""Line tracking: LSD segments outside the face regions, end points tracked with pyramidal LK,
collinear fragments merged into long lines with stable ids.

As in the paper, both end points of every detected segment (a *fragment*) are tracked forward
and backward; a fragment is kept while both forward-backward errors are within ``max_fb_error``
(2 px) and its orientation changes by at most ``max_angle_change`` (1 degree) between adjacent
frames, and dropped otherwise. New fragments are detected every ``detect_every`` frames, on a
grey image downscaled so its longer side is at most ``detect_side``.

**Forgetting.** A fragment is one detection carried forward by the flow, and it is forgotten
``forget_after`` frames (D) after that detection: a line stays only while detections keep
confirming it. With merging, every detected fragment is kept, and it replaces the tracked
fragments that lie within it (a detection that covers a tracked fragment confirms it, with its
fresh end points); a tracked fragment longer than a later detection stays beside it until its
own D frames are over. So no fragment's fate depends on anything before its detection, and the
tracker's fragments at frame t are a function of frames t - D + 1 .. t alone.

Every frame the fragments are then merged into lines (``jaxwarp.perception._merge``: collinear
fragments across small gaps and across heads, one total-least-squares line each), and each
merged line is emitted as segments lying exactly on its line, so that the line term gives the
whole line one direction. Fragments that were on one line, at the strict tolerances, in one of
the last ``merge_memory`` frames (H) stay joined with tolerances widened by ``merge_hold`` (no
flicker between merged and split); a detected fragment inherits that memory from the longest
tracked fragment it covers or overlaps. The memory is of the strict merges of those H frames
only, so the merged lines at frame t are a function of frames t - D - H + 1 .. t
(``LineTracker.window``): a tracker started at frame s (a multiple of ``detect_every``) emits the
lines of one that has run from frame 0, given the same frames and excluded regions, from frame
s + window on. A merged line keeps its id from frame to frame: it takes the id of the previous
frame's line that most of its fragments (by length) belonged to (ids are labels: two trackers
number them apart).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np

from ._frames import FlowFrame, as_rgb, lk_forward_backward
from ._merge import (candidate_pairs, connected_components, fit_lines, line_segments,
                     merge_fragments, near_region, region_integral)

__all__ = ["LineTracker", "split_outside"]


def _angles(seg: np.ndarray) -> np.ndarray:
    """Undirected orientation of segments (N, 4) in radians, in [0, pi)."""
    return np.mod(np.arctan2(seg[:, 3] - seg[:, 1], seg[:, 2] - seg[:, 0]), np.pi)


def _lengths(seg: np.ndarray) -> np.ndarray:
    return np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])


def split_outside(seg: np.ndarray, exclude: np.ndarray | None, min_length: float,
                  integral: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cut segments (N, 4) where they cross ``exclude`` (H, W) bool and keep the outside pieces.

    Returns the pieces (M, 4) at least ``min_length`` long and, for each, the index of the segment
    it came from. Segments are sampled every half pixel or closer; a piece ends at the last sample
    before the excluded region. ``integral``: ``cv2.integral`` of ``exclude``, if already computed
    (it only speeds up finding the segments that cross).
    """
    seg = np.asarray(seg, np.float64).reshape(-1, 4)
    if exclude is None or len(seg) == 0 or not exclude.any():
        keep = _lengths(seg) >= min_length
        return seg[keep], np.nonzero(keep)[0]
    k = np.nonzero(near_region(exclude, seg, integral)[0])[0]  # the others cannot cross
    height, width = exclude.shape
    n = np.ceil(2.0 * _lengths(seg[k])).astype(np.int64) + 2
    owner = np.repeat(np.arange(len(k)), n)
    start = np.cumsum(n) - n
    t = (np.arange(owner.size) - start[owner]) / (n[owner] - 1)
    s = seg[k][owner]
    xs = s[:, 0] + (s[:, 2] - s[:, 0]) * t
    ys = s[:, 1] + (s[:, 3] - s[:, 1]) * t
    ix = np.clip(np.floor(xs).astype(np.int64), 0, width - 1)
    iy = np.clip(np.floor(ys).astype(np.int64), 0, height - 1)
    good = ~exclude[iy, ix]
    crossed = np.bincount(owner, ~good, len(k)) > 0
    hit = np.zeros(len(seg), bool)
    hit[k[crossed]] = True
    clean = ~hit & (_lengths(seg) >= min_length)
    good &= crossed[owner]  # runs only on the segments that cross
    first = np.zeros(owner.size, bool)
    first[start] = True
    last = np.zeros(owner.size, bool)
    last[start + n - 1] = True
    a = np.nonzero(good & (first | ~np.r_[False, good[:-1]]))[0]  # where runs outside begin ...
    b = np.nonzero(good & (last | ~np.r_[good[1:], False]))[0]  # ... and end, in the same order
    p = np.stack([xs[a], ys[a], xs[b], ys[b]], axis=1)
    long = _lengths(p) >= min_length
    return (np.concatenate([seg[clean], p[long]]).reshape(-1, 4),
            np.concatenate([np.nonzero(clean)[0], k[owner[a]][long]]).astype(np.int64))


@dataclass
class LineTracker:
    """Streaming line tracker; ``update(frame, exclude=None)`` returns segments (L, 4).

    Rows are x0, y0, x1, y1 in frame pixels, outside ``exclude``. ``min_length`` (pixels;
    default 4 % of the frame's shorter side) is the shortest segment returned. ``ids`` after an
    update holds each returned segment's track id, stable while the line is tracked; with
    merging it is the id of the merged line the segment lies on (the segments of one line, on
    either side of a head, share it). ``detector`` is ``"lsd"`` (``cv2.createLineSegmentDetector``)
    or ``"fld"`` (``cv2.ximgproc`` FastLineDetector). At most ``max_lines`` fragments are tracked
    (default 300 without merging, the longest first; 450 with it, the most recently detected
    first, then the longest).

    Merging (``merge``, on by default; off returns the tracked fragments themselves with their
    own ids, as before merging existed): fragments whose directions agree within
    ``merge_angle`` degrees, whose end points lie within ``merge_offset`` px of their joint line
    (px of the image LSD runs on, so scaled with ``detect_side``: 1 px at 640x480, 2 px at
    1024x768 with the default ``detect_side``), and whose gap along it is at most ``merge_gap``
    px (default 30 % of the frame's shorter side, enough to pass behind a head) form one line
    (``merge_fragments``). Its covered stretches are returned on its fitted line
    (``line_segments``): gaps of at most ``bridge_gap`` px (default 10 % of the shorter side) that
    touch no excluded pixel are bridged, and an end within ``bridge_gap`` of the frame border is
    extended to it. ``merge_hold`` >= 1 widens the tolerances for fragments that were on one line
    (at the strict tolerances) in one of the last ``merge_memory`` frames. With merging,
    fragments down to ``merge_min_length`` px (default half of ``min_length``) are emitted while
    they lie on a line at least ``min_length`` long, and a detection replaces the tracked
    fragments it covers, so lines regain what tracking lost.

    ``forget_after`` (D, frames) is how long a fragment lives after the detection it comes from:
    one that no later detection has covered for D frames is dropped (a multiple of
    ``detect_every`` drops it on a detection's frame, so a line that is still there is detected
    again in the same frame). ``window`` is then the frames that the lines of a frame depend on
    (see the module docstring).

    ``fragments`` and ``fragment_ids`` hold the tracked fragments, ``fragment_lines`` the line id
    of each, ``fragment_born`` the frame (counted from the tracker's first) of the detection each
    comes from; ``merge_ms`` is the time the last update spent merging, in milliseconds.
    """

    min_length: float | None = None
    detect_every: int = 3
    detect_side: int = 640
    max_fb_error: float = 2.0
    max_angle_change: float = 1.0
    max_lines: int | None = None
    detector: str = "lsd"
    duplicate_distance: float = 3.0
    duplicate_angle: float = 3.0
    merge: bool = True
    merge_angle: float = 2.0
    merge_offset: float = 1.0
    merge_gap: float | None = None
    bridge_gap: float | None = None
    merge_hold: float = 1.5
    merge_min_length: float | None = None
    forget_after: int = 24
    merge_memory: int = 6

    def __post_init__(self) -> None:
        if self.detector not in ("lsd", "fld"):
            raise ValueError(f"detector must be 'lsd' or 'fld', got {self.detector!r}")
        for name in ("merge_angle", "merge_offset", "merge_gap", "bridge_gap", "merge_min_length"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (np.isfinite(self.merge_hold) and self.merge_hold >= 1.0):
            raise ValueError(f"merge_hold must be >= 1, got {self.merge_hold!r}")
        if self.max_lines is not None and (int(self.max_lines) != self.max_lines or self.max_lines < 0):
            raise ValueError(f"max_lines must be an integer >= 0, got {self.max_lines!r}")
        if not (isinstance(self.detect_every, (int, np.integer)) and self.detect_every >= 1):
            raise ValueError(f"detect_every must be an integer >= 1, got {self.detect_every!r}")
        if not (isinstance(self.forget_after, (int, np.integer)) and self.forget_after >= 1):
            raise ValueError(f"forget_after must be an integer >= 1, got {self.forget_after!r}")
        if not (isinstance(self.merge_memory, (int, np.integer)) and self.merge_memory >= 1):
            raise ValueError(f"merge_memory must be an integer >= 1, got {self.merge_memory!r}")
        self._det = None
        self.reset()

    def reset(self) -> None:
        """Forget all tracked lines (ids keep increasing)."""
        self.fragments = np.zeros((0, 4))
        self.fragment_ids = np.zeros(0, np.int64)
        self.fragment_lines = np.zeros(0, np.int64)
        self.fragment_born = np.zeros(0, np.int64)
        self.lines = np.zeros((0, 4))
        self.ids = np.zeros(0, np.int64)
        self._line_of: dict[int, int] = {}  # fragment id -> its line's id (ids only)
        self._memory = np.full((0, self.merge_memory), -1, np.int64)  # strict labels, last H frames
        self.merge_ms = 0.0
        self._prev: FlowFrame | None = None
        self._frame = -1
        self._last_detect = -(10**9)
        if not hasattr(self, "_next_id"):
            self._next_id = 0
            self._next_line_id = 0
            self._next_label = 0

    @property
    def window(self) -> int | None:
        """The frames the lines of a frame depend on, with merging: D + H - 1 (``forget_after``
        + ``merge_memory`` - 1). A tracker started at frame s, a multiple of ``detect_every``,
        emits from frame s + window on the lines that a tracker run from frame 0 emits, given
        the same frames and excluded regions. None without merging: that tracker drops the
        detections that duplicate a tracked fragment, so its past decides what it keeps."""
        return int(self.forget_after) + int(self.merge_memory) - 1 if self.merge else None

    @property
    def max_fragments(self) -> int:
        """The most fragments tracked: ``max_lines``, by default 300, or 450 with merging (which
        also keeps the short fragments that lie on a line)."""
        if self.max_lines is not None:
            return int(self.max_lines)
        return 450 if self.merge else 300

    def min_length_for(self, height: int, width: int) -> float:
        """The shortest segment kept in a frame of this size, in pixels."""
        return float(self.min_length) if self.min_length is not None else 0.04 * min(height, width)

    def fragment_length_for(self, height: int, width: int) -> float:
        """The shortest fragment tracked: ``min_length``, or with merging ``merge_min_length``
        (default half of ``min_length``; such short fragments are kept only on a line)."""
        min_len = self.min_length_for(height, width)
        if not self.merge:
            return min_len
        return float(self.merge_min_length) if self.merge_min_length is not None else 0.5 * min_len

    def merge_gap_for(self, height: int, width: int) -> float:
        """The longest gap along a line across which fragments are merged, in pixels."""
        return float(self.merge_gap) if self.merge_gap is not None else 0.3 * min(height, width)

    def bridge_gap_for(self, height: int, width: int) -> float:
        """The longest gap of a merged line that is bridged in its emitted segments, in pixels."""
        return float(self.bridge_gap) if self.bridge_gap is not None else 0.1 * min(height, width)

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
        """The points ``_update`` tracks from the previous frame: every fragment's end points."""
        return self.fragments.reshape(-1, 2)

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
        ii = region_integral(exclude) if exclude is not None else None
        min_len = self.min_length_for(height, width)
        frag_len = self.fragment_length_for(height, width)
        if self._prev is not None and len(self.fragments):
            self._track(self._prev, flow, frag_len, flowed)
        self._prev = flow
        self._keep(self._frame - self.fragment_born < self.forget_after)  # forget the unconfirmed
        if len(self.fragments) and exclude is not None:
            frags, parent = _in_place(*split_outside(self.fragments, exclude, frag_len, ii))
            ids = self._split_ids(self.fragment_ids, parent)
            self._keep(parent)
            self.fragments, self.fragment_ids = frags, ids
        if self._frame - self._last_detect >= self.detect_every:
            self._last_detect = self._frame
            new, _ = _in_place(*split_outside(self._detect_flow(flow), exclude, frag_len, ii))
            if self.merge:
                self._refresh(new, min(self.duplicate_distance, 2.0 * self._offset(flow)))
            else:
                frags = self.fragments
                new = self._novel(new, frags)
                room = max(0, self.max_fragments - len(frags))
                if len(new) > room:
                    new = new[np.argsort(-_lengths(new), kind="stable")[:room]]
                self._append(new, np.full((len(new), self.merge_memory), -1, np.int64))
        self.fragments = self.fragments.reshape(-1, 4)
        self.fragment_ids = self.fragment_ids.astype(np.int64)
        if self.merge:
            t0 = time.perf_counter()
            self._merge(flow, exclude, min_len, ii)
            self.merge_ms = (time.perf_counter() - t0) * 1e3
        else:
            self.fragment_lines = self.fragment_ids.copy()
            self.lines, self.ids = self.fragments.copy(), self.fragment_ids.copy()
        return self.lines.copy()

    def _keep(self, k: np.ndarray) -> None:
        """Keep the fragments ``k`` (a bool mask or indices) in every per-fragment array."""
        self.fragments, self.fragment_ids = self.fragments[k], self.fragment_ids[k]
        self.fragment_born, self._memory = self.fragment_born[k], self._memory[k]

    def _append(self, new: np.ndarray, memory: np.ndarray) -> np.ndarray:
        """Add fragments detected in this frame, after the others (the arrays stay in the
        order of their detections); returns their ids."""
        new = np.asarray(new, np.float64).reshape(-1, 4)
        ids = np.arange(self._next_id, self._next_id + len(new), dtype=np.int64)
        self._next_id += len(new)
        self.fragments = np.concatenate([self.fragments.reshape(-1, 4), new])
        self.fragment_ids = np.concatenate([self.fragment_ids, ids])
        self.fragment_born = np.concatenate([self.fragment_born, np.full(len(new), self._frame, np.int64)])
        self._memory = np.concatenate([self._memory, memory.reshape(-1, self.merge_memory)])
        return ids

    def _offset(self, flow: FlowFrame) -> float:
        """``merge_offset`` in frame pixels: scaled by the size of the pixels LSD ran on."""
        height, width = flow.shape
        if flow.side == self.detect_side:
            return self.merge_offset * max(height, width) / max(flow.small_size)
        return self.merge_offset * max(1.0, max(height, width) / self.detect_side)

    def _merge(self, flow: FlowFrame, exclude: np.ndarray | None, min_len: float, ii: np.ndarray | None) -> None:
        """Merge the fragments into lines, give each line its id, and emit its segments.

        The hysteresis (``merge_hold``) holds for fragments that shared a strict line in one of
        the last ``merge_memory`` frames (``_memory``); this frame's strict lines (the merge at
        ``merge_hold`` = 1, without a prior: a function of this frame's fragments alone) then
        become the newest column of the memory. Short fragments on short lines are left out of
        the lines (they stay tracked: what is dropped must not depend on the lines)."""
        height, width = flow.shape
        frags = self.fragments
        offset, gap = self._offset(flow), self.merge_gap_for(height, width)
        held = _memory_classes(self._memory)
        labels, strict = merge_fragments(frags, max_angle=self.merge_angle, max_offset=offset,
                                         max_gap=gap, hold=self.merge_hold, prior=held, strict=True)
        self._memory = np.concatenate([self._memory[:, 1:], (strict + self._next_label)[:, None]], axis=1)
        self._next_label += int(strict.max()) + 1 if len(strict) else 0
        # short fragments count only on a line: alone (or on a short line) they are left out
        use = np.ones(len(frags), bool)
        if len(frags):
            fit = fit_lines(frags, labels)
            use = ~((fit.extent[:, 1] - fit.extent[:, 0] < min_len)[labels] & (_lengths(frags) < min_len))
        prior = np.array([self._line_of.get(int(i), -1) for i in self.fragment_ids], np.int64)
        line_ids = self._line_ids(labels, prior, _lengths(frags))
        self.fragment_lines = line_ids[labels] if len(labels) else np.zeros(0, np.int64)
        self._line_of = dict(zip(self.fragment_ids.tolist(), self.fragment_lines.tolist()))
        shown = np.unique(labels[use], return_inverse=True)
        bridge = self.bridge_gap_for(height, width)
        out, owner = line_segments(frags[use], shown[1].astype(np.int64).reshape(-1), exclude,
                                   bridge_gap=bridge, min_length=min_len, frame=(height, width),
                                   border_reach=bridge, integral=ii)
        if exclude is not None and len(out):
            out, parent = split_outside(out, exclude, min_len, ii)  # the fitted line may graze a region
            owner = owner[parent]
        self.lines = out.reshape(-1, 4)
        self.ids = line_ids[shown[0][owner]].astype(np.int64) if len(owner) else np.zeros(0, np.int64)

    def _line_ids(self, labels: np.ndarray, prior: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """Ids of the merged lines: each takes the previous line that most of its fragments (by
        length) were on, one line per id, the heaviest claims first; the rest get new ids."""
        n = int(labels.max()) + 1 if len(labels) else 0
        ids = np.full(n, -1, np.int64)
        has = prior >= 0
        if has.any():
            span = int(prior.max()) + 1
            key, inv = np.unique(labels[has] * span + prior[has], return_inverse=True)
            votes = np.bincount(inv.reshape(-1), weight[has], len(key))
            taken: set[int] = set()
            for k in np.argsort(-votes, kind="stable"):
                g, old = int(key[k] // span), int(key[k] % span)
                if ids[g] < 0 and old not in taken:
                    ids[g] = old
                    taken.add(old)
        fresh = ids < 0
        ids[fresh] = np.arange(self._next_line_id, self._next_line_id + int(fresh.sum()))
        self._next_line_id += int(fresh.sum())
        return ids

    def _split_ids(self, ids: np.ndarray, parent: np.ndarray) -> np.ndarray:
        """Ids for split pieces: the first piece of a fragment keeps its id, others get new ones."""
        out = ids[parent].copy()
        seen: set[int] = set()
        for k, p in enumerate(parent):
            if p in seen:
                out[k] = self._next_id
                self._next_id += 1
                if int(ids[p]) in self._line_of:  # a piece stays on its parent's line
                    self._line_of[int(out[k])] = self._line_of[int(ids[p])]
            seen.add(int(p))
        return out

    def _track(self, prev: FlowFrame, cur: FlowFrame, min_len: float, flowed: tuple | None = None) -> None:
        """Move end points with forward-backward LK; drop unreliable or rotated fragments."""
        height, width = cur.shape
        new, err = flowed if flowed is not None else lk_forward_backward(prev, cur, self._flow_points())
        new = new.reshape(-1, 4).astype(np.float64)
        err = err.reshape(-1, 2)
        dang = np.abs(_angles(new) - _angles(self.fragments))
        dang = np.degrees(np.minimum(dang, np.pi - dang))
        inside = (new[:, [0, 2]] >= 0).all(1) & (new[:, [0, 2]] <= width).all(1)
        inside &= (new[:, [1, 3]] >= 0).all(1) & (new[:, [1, 3]] <= height).all(1)
        keep = (err <= self.max_fb_error).all(1) & (dang <= self.max_angle_change) & inside
        keep &= _lengths(new) >= min_len
        self.fragments = new
        self._keep(keep)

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

    def _refresh(self, new: np.ndarray, dist: float) -> None:
        """Add a detection's fragments to the tracked ones (merging on).

        Every detected fragment is kept, and a tracked fragment that lies within a detected one
        (directions within ``duplicate_angle``, both ends within ``dist`` px of its line and
        inside its extent) is replaced by it: the detection confirms it with fresh end points,
        so tracked lines regain the parts LK lost. A tracked fragment that a shorter detection
        lies within stays beside it (the merge joins them) until its ``forget_after`` frames
        are over. A detected fragment that covers, overlaps or lies within tracked ones
        (collinear within ``dist``) takes the merge memory and line of the longest of them.
        Directions are compared with their polarity, so the two edges of a thin band never
        replace each other. At most ``max_lines`` fragments are kept: the most recently
        detected, then the longest. So which fragments are kept depends on nothing before their
        detections, nor on older fragments (the inherited memory is of the last
        ``merge_memory`` frames only; see ``window``).
        """
        new = new.reshape(-1, 4)
        old = self.fragments
        memory = np.full((len(new), self.merge_memory), -1, np.int64)
        line = np.full(len(new), -1, np.int64)
        if len(new) and len(old):
            inside_new, inside_old, overlap = _relations(new, old, self.duplicate_angle, dist)  # (Nn, No)
            claim = inside_new | inside_old | overlap
            score = np.where(claim, _lengths(old)[None, :], -1.0)
            best = score.argmax(1)
            has = score.max(1) >= 0
            memory[has] = self._memory[best[has]]
            old_line = np.array([self._line_of.get(int(i), -1) for i in self.fragment_ids], np.int64)
            line[has] = old_line[best[has]]
            self._keep(~inside_old.any(0))
        ids = self._append(new, memory)
        for i, l in zip(ids.tolist(), line.tolist()):
            if l >= 0:
                self._line_of[i] = l
        if len(self.fragments) > self.max_fragments:
            rank = np.lexsort((-_lengths(self.fragments), -self.fragment_born))
            self._keep(np.sort(rank[: self.max_fragments]))


def _in_place(pieces: np.ndarray, parent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``split_outside``'s pieces in the order of the segments they come from (each segment's
    pieces along it), so that a fragment's pieces take its place among the others."""
    order = np.argsort(parent, kind="stable")
    return pieces[order], parent[order]


def _memory_classes(memory: np.ndarray) -> np.ndarray:
    """Prior labels for ``merge_fragments`` from the merge memory (N, H): fragments that share a
    label >= 0 in some column are in one class (closed transitively); -1 for a fragment with no
    memory."""
    n = len(memory)
    a, b = [], []
    for col in memory.T:
        k = np.nonzero(col >= 0)[0]
        k = k[np.argsort(col[k], kind="stable")]
        same = col[k[1:]] == col[k[:-1]]
        a.append(k[:-1][same])
        b.append(k[1:][same])
    if n == 0:
        return np.zeros(0, np.int64)
    labels = connected_components(n, np.concatenate(a), np.concatenate(b))
    return np.where((memory >= 0).any(1), labels, -1).astype(np.int64)


def _relations(a: np.ndarray, b: np.ndarray, max_angle: float, max_dist: float):
    """Segment a_i lies *within* segment b_j (directed angles within ``max_angle`` degrees, both
    ends of a_i within ``max_dist`` px of b_j's line and inside its extent, give or take
    ``max_dist``), b_j within a_i, and a_i *overlaps* b_j (the same, but the extents need only
    intersect). Returns three (Na, Nb) bool matrices; the candidates come from
    ``candidate_pairs``, not from all Na x Nb pairs."""
    within = np.zeros((len(a), len(b)), bool)
    contains = np.zeros((len(a), len(b)), bool)
    overlap = np.zeros((len(a), len(b)), bool)
    i, j = candidate_pairs(np.concatenate([a, b]), max_angle, max_dist)
    cross = (i < len(a)) & (j >= len(a))
    i, j = i[cross], j[cross] - len(a)
    if len(i) == 0:
        return within, contains, overlap
    ua, ub = a[i, 2:] - a[i, :2], b[j, 2:] - b[j, :2]
    la, lb = np.maximum(np.hypot(ua[:, 0], ua[:, 1]), 1e-9), np.maximum(np.hypot(ub[:, 0], ub[:, 1]), 1e-9)
    ua, ub = ua / la[:, None], ub / lb[:, None]
    same = (ua * ub).sum(1) >= np.cos(np.radians(max_angle))

    def inside(p, q, lq, uq):
        """Both ends of p on q's line within max_dist; positions along q."""
        near = np.ones(len(p), bool)
        t = []
        for end in (p[:, :2], p[:, 2:]):
            rel = end - q[:, :2]
            t.append((rel * uq).sum(1))
            near &= np.abs(rel[:, 0] * uq[:, 1] - rel[:, 1] * uq[:, 0]) <= max_dist
        return near, np.minimum(t[0], t[1]), np.maximum(t[0], t[1])

    near, lo, hi = inside(a[i], b[j], lb, ub)
    w_in = same & near & (lo >= -max_dist) & (hi <= lb + max_dist)
    w_ov = same & near & (hi >= 0) & (lo <= lb)
    near2, lo2, hi2 = inside(b[j], a[i], la, ua)
    c_in = same & near2 & (lo2 >= -max_dist) & (hi2 <= la + max_dist)
    within[i[w_in], j[w_in]] = True
    contains[i[c_in], j[c_in]] = True
    overlap[i[w_ov], j[w_ov]] = True
    return within, contains, overlap
