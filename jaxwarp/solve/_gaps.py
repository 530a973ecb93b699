"""Gaps in a face track: a face whose box is missing for a few frames keeps its correction.

A detector misses a face now and then, and a caller's boxes can have holes. Without a box the
face term switches off for those frames and back on after, which the output shows as the face
losing its correction and as wobble. `fill_frame` puts the missing faces back into a frame's
`FrameData` (face_ids, face_boxes, face_member, face_weight, face_centre):

- a gap with a sighting on either side (frames i0 < m < i1, at most `max_gap` frames missing) is
  filled by interpolation: the box moves linearly from i0 to i1, and the region is each side's
  region moved and scaled with its box onto the interpolated box, blended by the distance;
- a gap whose end is not known (a stream whose lookahead does not reach it yet) holds the last
  box and region, with the face weight fading linearly to 0 over `hold` + 1 frames.

Full mode knows every frame, so it fills every gap inside the clip (up to `max_gap`); the
streaming modes fill a gap that closes within the frames they have, and hold otherwise. The
face weight w_k = tanh(2 r_k / r_max) (Eq. face_term) and the region's centre on the
stereographic mesh are recomputed for the filled box, as `frame_data` computes them.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple

import numpy as np

from .._config import Config
from ..energy import FrameData, face_weight, region_centre

__all__ = ["FaceRow", "face_row", "fill_frame", "extrapolate", "MAX_GAP", "HOLD"]

MAX_GAP = 30  # frames: the longest gap filled (1 s at 30 fps)
HOLD = 4  # frames: a gap whose end is not known holds the last box this long, fading


class FaceRow(NamedTuple):
    """One face of one frame: its box (x0, y0, x1, y1) and region membership (R, C)."""

    box: np.ndarray
    member: np.ndarray


def face_row(cfg: Config, frame, tid: int) -> FaceRow | None:
    """Track `tid`'s face in a `FrameData` or a record with cropped memberships (`CompactFrame`),
    or None where it is absent."""
    ids = frame.face_ids.tolist()
    if tid not in ids:
        return None
    k = ids.index(tid)
    box = np.asarray(frame.face_boxes[k], np.float64)
    if isinstance(frame, FrameData):
        return FaceRow(box, np.asarray(frame.face_member[k], np.float64))
    if hasattr(frame, "member_box"):  # CompactFrame or the solver's packed FrameData
        r0, r1, c0, c1 = frame.member_box[k].tolist()
        m = np.zeros((cfg.rows, cfg.cols))
        m[r0:r1, c0:c1] = frame.member[k]
        return FaceRow(box, m)
    raise TypeError(f"expected FrameData or CompactFrame, got {type(frame).__name__}")


def _bilinear(img: np.ndarray, r: np.ndarray, c: np.ndarray) -> np.ndarray:
    """img sampled at fractional (row, col), 0 outside."""
    R, C = img.shape
    r0, c0 = np.floor(r).astype(int), np.floor(c).astype(int)
    fr, fc = r - r0, c - c0
    out = np.zeros(r.shape)
    for dr, wr in ((0, 1 - fr), (1, fr)):
        for dc, wc in ((0, 1 - fc), (1, fc)):
            rr, cc = r0 + dr, c0 + dc
            ok = (rr >= 0) & (rr < R) & (cc >= 0) & (cc < C)
            out += np.where(ok, wr * wc * img[np.clip(rr, 0, R - 1), np.clip(cc, 0, C - 1)], 0.0)
    return out


def _move_region(cfg: Config, row: FaceRow, box: np.ndarray) -> np.ndarray:
    """The region `row.member` moved and scaled with its box onto `box`: (R, C)."""
    if np.allclose(row.box, box):
        return row.member
    hx, hy = cfg.cell
    R, C = cfg.rows, cfg.cols
    bx0, by0, bx1, by1 = row.box
    x0, y0, x1, y1 = box
    sx = (bx1 - bx0) / max(x1 - x0, 1e-9)
    sy = (by1 - by0) / max(y1 - y0, 1e-9)
    gx = np.arange(C)[None, :] * hx
    gy = np.arange(R)[:, None] * hy
    # the point of the old region that lands on each vertex of the new one
    src_x = 0.5 * (bx0 + bx1) + (gx - 0.5 * (x0 + x1)) * sx
    src_y = 0.5 * (by0 + by1) + (gy - 0.5 * (y0 + y1)) * sy
    src_x, src_y = np.broadcast_to(src_x, (R, C)), np.broadcast_to(src_y, (R, C))
    return np.clip(_bilinear(row.member, src_y / hy, src_x / hx), 0.0, 1.0)


Lookup = Callable[[int], "tuple[int, FaceRow] | None"]


def fill_frame(cfg: Config, fd: FrameData, m: int, tracks, before: Lookup, after: Lookup, *,
               max_gap: int = MAX_GAP, hold: int = HOLD) -> tuple[FrameData, list[int]]:
    """Frame m's data with the faces of `tracks` that it misses filled in; (data, filled ids).

    `before(tid)` gives the last sighting (i0 < m, its `FaceRow`) of a track, `after(tid)` the
    next one (i1 > m) among the frames known, each or None. A track is filled by interpolation
    when both exist and i1 - i0 - 1 <= max_gap, else held (fading) when m - i0 <= hold and
    m - i0 <= max_gap, else left out.
    """
    have = set(fd.face_ids.tolist())
    add = []  # (tid, box, member, weight)
    for tid in tracks:
        if tid in have:
            continue
        b = before(tid)
        if b is None:
            continue
        i0, row0 = b
        a = after(tid)
        if a is not None and a[0] - i0 - 1 <= max_gap:
            i1, row1 = a
            u = (m - i0) / (i1 - i0)
            box = (1 - u) * row0.box + u * row1.box
            member = ((1 - u) * _move_region(cfg, row0, box)
                      + u * _move_region(cfg, row1, box))
            w = face_weight(box, cfg.width, cfg.height)
        elif m - i0 <= min(hold, max_gap):
            box, member = row0.box, row0.member
            w = face_weight(box, cfg.width, cfg.height) * (1.0 - (m - i0) / (hold + 1))
        else:
            continue
        if member.sum() < 3.0 or w <= 0:  # as frame_data: too small a region is no face
            continue
        add.append((tid, box, member, w))
    if not add:
        return fd, []
    ids = np.concatenate([fd.face_ids, np.array([t for t, *_ in add], np.int64)])
    boxes = np.concatenate([fd.face_boxes.reshape(-1, 4), np.stack([b for _, b, _, _ in add])])
    members = np.concatenate([fd.face_member.reshape(-1, cfg.rows, cfg.cols),
                              np.stack([mm for _, _, mm, _ in add])])
    weights = np.concatenate([fd.face_weight, np.array([w for *_, w in add])])
    centres = [region_centre(mm, fd.stereo) for _, _, mm, _ in add]
    centres = np.concatenate([fd.face_centre.reshape(-1, 2), np.stack(centres)])
    out = dataclasses.replace(fd, face_ids=ids, face_boxes=boxes, face_member=members,
                              face_weight=weights, face_centre=centres)
    return out, [t for t, *_ in add]


def extrapolate(cfg: Config, before: FrameData, last: FrameData, step: int,
                count: int) -> list[FrameData]:
    """The `count` frames after `last`, predicted: each face moves on at constant velocity.

    A face in both frames moves its box by (box_last - box_before) / step a frame (`before` is
    `step` frames before `last`), its region moved with it (`_move_region`, the box before the
    frame's clip, so that a head that leaves the frame takes its region with it); its weight
    and stereographic centre are recomputed for the box clipped to the frame, as `frame_data`
    computes them, and a region left with fewer than 3 vertices' worth is dropped. A face only
    in `last` stays where it is. Lines, the mesh and the focal length are `last`'s. This is
    the streaming tail's guess of the frames not seen yet (`Config.tail`).
    """
    ids = last.face_ids.tolist()
    old = {int(t): k for k, t in enumerate(before.face_ids.tolist())}
    hi = np.array([cfg.width, cfg.height, cfg.width, cfg.height], np.float64)
    out = []
    for j in range(1, count + 1):
        keep, boxes, members, weights, centres = [], [], [], [], []
        for k, tid in enumerate(ids):
            box = np.asarray(last.face_boxes[k], np.float64)
            member = np.asarray(last.face_member[k], np.float64)
            w = float(last.face_weight[k])
            if int(tid) in old and step > 0:
                v = (box - np.asarray(before.face_boxes[old[int(tid)]], np.float64)) / step
                moved = box + j * v
                member = _move_region(cfg, FaceRow(box, member), moved)
                box = np.clip(moved, 0.0, hi)
                if box[2] - box[0] <= 0 or box[3] - box[1] <= 0 or member.sum() < 3.0:
                    continue
                w = face_weight(box, cfg.width, cfg.height)
            keep.append(k)
            boxes.append(box)
            members.append(member)
            weights.append(w)
            centres.append(region_centre(member, last.stereo))
        out.append(dataclasses.replace(
            last, face_ids=np.asarray(last.face_ids, np.int64)[keep],
            face_boxes=np.reshape(boxes, (-1, 4)),
            face_member=np.reshape(members, (-1, cfg.rows, cfg.cols)),
            face_weight=np.array(weights, np.float64), face_centre=np.reshape(centres, (-1, 2))))
    return out
