"""The frames a `MeshSolver` holds between push and solve: records, face slots and gap filling.

Streaming modes hold the frames their next blocks need as `FrameData`. Full mode holds every
frame until `finish` as a small record: a `CompactFrame` as it is, or a `FrameData` packed
(`PackedFrame`: no stereographic mesh, the memberships cropped, the line pieces in float32).
`FrameStore.frame(i)` gives frame i back as `FrameData` with its track gaps filled
(`fill_frame`) and its face slots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._config import Config
from ..energy import CompactFrame, FrameData, expand
from ..projection import stereographic_mesh, uniform_grid
from ._driver import SlotAssigner
from ._gaps import FaceRow, face_row, fill_frame

__all__ = ["PackedFrame", "pack", "unpack", "FrameStore", "check_frame"]


@dataclass(frozen=True)
class PackedFrame:
    """A `FrameData` kept small: what `CompactFrame` keeps, with the line pieces instead of the
    segments (a `FrameData` does not know its segments).

    Attributes:
        focal, face_ids, face_boxes, face_weight, face_centre: as in `FrameData`.
        member_box, member: face k's nonzero membership crop (as in `CompactFrame`).
        line_quad, line_coef, line_normal: the line pieces, int32 / float32.
    """

    focal: float
    face_ids: np.ndarray
    face_boxes: np.ndarray
    face_weight: np.ndarray
    face_centre: np.ndarray
    member_box: np.ndarray
    member: tuple
    line_quad: np.ndarray
    line_coef: np.ndarray
    line_normal: np.ndarray


def _crop(m: np.ndarray) -> tuple[int, int, int, int]:
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if not rows.size:
        return 0, 0, 0, 0
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def pack(fd: FrameData) -> PackedFrame:
    boxes = [_crop(m) for m in fd.face_member]
    crops = tuple(np.ascontiguousarray(m[r0:r1, c0:c1], dtype=np.float32)
                  for m, (r0, r1, c0, c1) in zip(fd.face_member, boxes))
    return PackedFrame(
        focal=fd.focal, face_ids=fd.face_ids, face_boxes=fd.face_boxes,
        face_weight=fd.face_weight, face_centre=fd.face_centre,
        member_box=np.array(boxes, dtype=np.int32).reshape(-1, 4), member=crops,
        line_quad=fd.line_quad.astype(np.int32), line_coef=fd.line_coef.astype(np.float32),
        line_normal=fd.line_normal.astype(np.float32))


def unpack(cfg: Config, p: PackedFrame) -> FrameData:
    R, C = cfg.rows, cfg.cols
    stereo = stereographic_mesh(uniform_grid(cfg.height, cfg.width, R, C), cfg.height,
                                cfg.width, p.focal)
    member = np.zeros((len(p.member), R, C))
    for k, ((r0, r1, c0, c1), crop) in enumerate(zip(p.member_box.tolist(), p.member)):
        member[k, r0:r1, c0:c1] = crop
    return FrameData(
        focal=p.focal, stereo=stereo, face_ids=p.face_ids, face_boxes=p.face_boxes,
        face_member=member, face_weight=p.face_weight, face_centre=p.face_centre,
        line_quad=p.line_quad.astype(np.int64), line_coef=p.line_coef.astype(np.float64),
        line_normal=p.line_normal.astype(np.float64))


def check_frame(cfg: Config, frame, index: int):
    """The frame if it is a `FrameData` or `CompactFrame` made for this configuration's mesh;
    a clear error otherwise."""
    if not isinstance(frame, (FrameData, CompactFrame)):
        raise TypeError(f"frame {index}: expected FrameData or CompactFrame (jaxwarp.frame_data "
                        f"/ compact_frame), got {type(frame).__name__}")
    R, C = cfg.rows, cfg.cols
    if isinstance(frame, FrameData) and frame.stereo.shape != (R, C, 2):
        raise ValueError(f"frame {index}: its data is for a {frame.stereo.shape[1]}x"
                         f"{frame.stereo.shape[0]} mesh, the solver's Config has {C}x{R}; "
                         f"build it with the same Config")
    ids = np.asarray(frame.face_ids).tolist()
    if len(set(ids)) != len(ids):
        raise ValueError(f"frame {index}: two faces have the same track id: {ids}")
    return frame


class FrameStore:
    """Frames by index, pushed in order, with their face slots and the gap filling.

    Args:
        compact: keep full mode's small records (otherwise `FrameData`).
        fill: fill gaps in the face tracks (`fill_frame`); `max_gap`, `hold` as there.
    """

    def __init__(self, cfg: Config, *, compact: bool, fill: bool, max_gap: int, hold: int):
        self.cfg = cfg
        self.compact, self.fill = compact, fill
        self.max_gap, self.hold = int(max_gap), int(hold)
        self.assigner = SlotAssigner(reserve=self.max_gap if fill else 0)
        self.records: dict[int, object] = {}
        self.slots: dict[int, dict] = {}
        self.ids: dict[int, tuple] = {}
        self._gone: dict[int, tuple[int, FaceRow, int]] = {}  # track -> its last dropped sighting
        self.received = 0

    def add(self, frame) -> int:
        i = self.received
        frame = check_frame(self.cfg, frame, i)
        if self.compact:
            rec = pack(frame) if isinstance(frame, FrameData) else frame
        else:
            rec = frame if isinstance(frame, FrameData) else expand(self.cfg, frame)
        self.records[i] = rec
        self.ids[i] = tuple(int(t) for t in rec.face_ids.tolist())
        self.slots[i] = self.assigner.assign(self.ids[i])
        self.received += 1
        return i

    def _data(self, i: int) -> FrameData:
        rec = self.records[i]
        if isinstance(rec, FrameData):
            return rec
        if isinstance(rec, PackedFrame):
            return unpack(self.cfg, rec)
        return expand(self.cfg, rec)

    def _before(self, m: int, tid: int):
        for i in range(m - 1, m - self.max_gap - 2, -1):
            if i in self.ids:
                if tid in self.ids[i]:
                    return i, face_row(self.cfg, self.records[i], tid)
            elif tid in self._gone and self._gone[tid][0] == i:
                return i, self._gone[tid][1]
        return None

    def _after(self, m: int, tid: int):
        for i in range(m + 1, min(self.received, m + self.max_gap + 2)):
            if tid in self.ids.get(i, ()):
                return i, face_row(self.cfg, self.records[i], tid)
        return None

    def _slot_at(self, i: int, tid: int) -> int | None:
        if i in self.slots:
            return self.slots[i].get(tid)
        g = self._gone.get(tid)
        return g[2] if g is not None and g[0] == i else None

    def frame(self, m: int) -> tuple[FrameData, dict]:
        """Frame m as `FrameData` with its gaps filled, and its track -> slot map."""
        fd, slots = self._data(m), self.slots[m]
        if not self.fill:
            return fd, slots
        tracks = set()
        for i in range(max(0, m - self.max_gap - 1), m):
            tracks.update(self.ids.get(i, ()))
        tracks.update(t for t, g in self._gone.items() if g[0] >= m - self.max_gap - 1)
        tracks -= set(self.ids[m])
        if not tracks:
            return fd, slots
        fd, added = fill_frame(self.cfg, fd, m, sorted(tracks), lambda t: self._before(m, t),
                               lambda t: self._after(m, t), max_gap=self.max_gap, hold=self.hold)
        if added:
            slots = dict(slots)
            for tid in added:
                b = self._before(m, tid)
                slots[tid] = self._slot_at(b[0], tid)
        return fd, slots

    def drop(self, below: int) -> None:
        """Forget the frames before `below` (their last face sightings stay for gap filling)."""
        for i in sorted(i for i in self.records if i < below):
            if self.fill:
                for tid in self.ids[i]:
                    self._gone[tid] = (i, face_row(self.cfg, self.records[i], tid),
                                       self.slots[i][tid])
            del self.records[i], self.slots[i], self.ids[i]
        for tid in [t for t, g in self._gone.items() if g[0] < below - self.max_gap - 2]:
            del self._gone[tid]

