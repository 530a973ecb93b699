"""A long video shared among workers (`jaxwarp batch --split FRAMES`): the plan, and the join of
the segments' per-frame records into the records of one video.

Three stages, so that the mesh solve is the one a single worker makes:

1. **Perceive**, in parallel: segment k owns frames [a_k, b_k). Its worker decodes from
   a_k - W (W frames of warm-up, so that its trackers settle and its face tracks can be matched
   to the segment before; at least the perception's window, `perception_window`, and rounded
   back to a multiple of `detection_period`, so that its detectors run on the frames a single
   worker runs them on), perceives every frame through
   its `jaxwarp.Corrector`, and keeps the compact record (`jaxwarp.energy.CompactFrame`, a few
   kB) of each frame it owns and the face boxes of every frame it perceived. It perceives on to
   b_k + L (`backfill_lead`): full mode follows a face track found late back over the frames
   before it (`jaxwarp.perception.FaceBackfill`), so the faces of frame t depend on frames up to
   t + L; perception is causal otherwise.
2. **Solve**, once: the records are joined (`join_records`: the face track ids of each segment
   are matched to the segment before in the warm-up frames they share, by box overlap, so that
   the coherence term links a face across the seam) and solved as one video by
   `jaxwarp.solve.MeshSolver` in full mode, exactly as `jaxwarp correct` solves it (on a long
   video, block Gauss-Seidel sweeps with a coarse correction in time, converged to the joint
   solve).
3. **Render**, in parallel: each worker decodes its frames again, renders them with the joint
   meshes and encodes its piece; the pieces are joined by copying their packets, with the
   source's audio (`_join`).

Then the only difference from one worker could be perception at the segment starts. The line
tracker forgets: its lines at frame t are a function of frames t - `perception_window()` .. t
(`perception.LineTracker.window`), so a segment that starts perceiving that many frames early,
on a multiple of `detection_period`, has from a_k on the lines one worker has. The face tracker
has no such bound, but it settles within its first detections: its tracks are matched across
the seam and its boxes are the detector's on every detection frame. So the default warm-up is
the perception's window, and a shorter one is raised to it (`split_warmup`).
`bench/batch.py --segments` measures what a split does to the meshes.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "plan_segments", "detection_period", "perception_window", "split_warmup",
           "backfill_lead",
           "match_tracks", "relabel", "join_records", "MATCH_IOU"]

Face = tuple  # (track_id, x0, y0, x1, y1)
MATCH_IOU = 0.5  # the least mean box overlap of two tracks that are one face


@dataclass(frozen=True)
class Segment:
    """Segment `index`: frames [perceive) are perceived, [emit) are its own (their records are
    kept, and it renders them)."""

    index: int
    perceive: tuple[int, int]
    emit: tuple[int, int]

    @property
    def warmup(self) -> int:
        return self.emit[0] - self.perceive[0]


def detection_period() -> int:
    """The frames after which perception's detection schedule repeats: the least common
    multiple of the face and line trackers' detection intervals (the defaults `Perception()`
    uses). A segment whose perception starts on a multiple of it runs its detectors on the
    frames a single worker runs them on."""
    from ..perception import FaceTracker, LineTracker

    every = [{f.name: f.default for f in dataclasses.fields(c)}["detect_every"]
             for c in (FaceTracker, LineTracker)]
    return math.lcm(*(int(e) for e in every))


def perception_window() -> int:
    """The frames before a frame that its lines depend on: the window of the line tracker that
    `Perception()` uses (`LineTracker.window`: its `forget_after` + `merge_memory` - 1). A
    tracker started that many frames early, on a multiple of `detection_period`, holds the
    lines of one started at frame 0 (`Perception.window`, without building its models)."""
    from ..perception import LineTracker

    return int(LineTracker().window)


def backfill_lead(backfill: int | None = None) -> int:
    """The frames after a frame that its faces depend on: the most a full-mode Corrector holds
    back to follow face tracks back (`backfill`, the `--backfill` given; None: the default,
    `jaxwarp.pipeline.BACKFILL`)."""
    from ..pipeline import BACKFILL

    return int(BACKFILL if backfill is None else backfill)


def split_warmup(warmup: int | None) -> int:
    """The warm-up a split uses: `perception_window()` by default (None), and a shorter one
    raised to it with a warning (a segment would otherwise start with other lines than one
    worker has, and give other meshes)."""
    need = perception_window()
    if warmup is None:
        return need
    warmup = int(warmup)
    if warmup < 0:
        raise ValueError(f"warm-up must be >= 0, got {warmup}")
    if warmup < need:
        warnings.warn(f"a split warm-up of {warmup} frames is shorter than the perception's "
                      f"window ({need} frames: the frames a frame's lines depend on); using "
                      f"{need}, so that every segment has the lines one worker has",
                      UserWarning, stacklevel=2)
        return need
    return warmup


def plan_segments(n: int, length: int, warmup: int, phase: int = 1,
                  lead: int = 0) -> list[Segment]:
    """Split n frames into segments of `length` frames, each perceived from at least `warmup`
    frames before its first, the start rounded down to a multiple of `phase` (see
    `detection_period`), to `lead` frames after its last (see `backfill_lead`). A video not
    longer than 1.5 segments is one segment; a last piece shorter than half a segment joins the
    one before."""
    n, length, warmup, phase, lead = int(n), int(length), int(warmup), int(phase), int(lead)
    if lead < 0:
        raise ValueError(f"lead must be >= 0, got {lead}")
    if length <= 0:
        raise ValueError(f"segment length must be > 0, got {length}")
    if warmup < 0:
        raise ValueError(f"warm-up must be >= 0, got {warmup}")
    if phase < 1:
        raise ValueError(f"phase must be >= 1, got {phase}")
    if n <= length * 3 // 2:
        return [Segment(0, (0, n), (0, n))]
    starts = list(range(0, n, length))
    if n - starts[-1] < length // 2:
        starts.pop()
    ends = starts[1:] + [n]
    return [Segment(k, (max(0, (a - warmup) // phase * phase), min(n, b + lead)), (a, b))
            for k, (a, b) in enumerate(zip(starts, ends))]


def _iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def match_tracks(prev: dict[int, list], cur: dict[int, list],
                 min_iou: float = MATCH_IOU) -> dict[int, int]:
    """Which track of `cur` is which track of `prev`: cur id -> prev id.

    `prev` and `cur` map frame indices to that frame's faces `(track_id, x0, y0, x1, y1)`, as two
    trackers saw the same frames. Two tracks are one face when their boxes' IoU, averaged over
    the frames where both are present, is at least `min_iou`; the pairs are taken greedily, the
    best first, each track at most once.
    """
    total: dict[tuple[int, int], float] = {}
    count: dict[tuple[int, int], int] = {}
    for f in sorted(set(prev) & set(cur)):
        for p in prev[f]:
            for c in cur[f]:
                key = (int(c[0]), int(p[0]))
                total[key] = total.get(key, 0.0) + _iou(p[1:5], c[1:5])
                count[key] = count.get(key, 0) + 1
    ranked = sorted(((total[k] / count[k], k) for k in total), key=lambda t: (-t[0], t[1]))
    out: dict[int, int] = {}
    taken: set[int] = set()
    for score, (c, p) in ranked:
        if score < min_iou:
            break
        if c not in out and p not in taken:
            out[c] = p
            taken.add(p)
    return out


def relabel(record, faces: list, ids: dict[int, int]):
    """A frame's `CompactFrame` and faces with track ids renamed by `ids` (old -> new) and put in
    the order of the new ids, as a tracker lists its faces (the order decides the face slots)."""
    faces = sorted(((ids[int(f[0])], *f[1:]) for f in faces), key=lambda f: f[0])
    new = np.array([ids[int(t)] for t in record.face_ids.tolist()], dtype=np.int64)
    order = np.argsort(new, kind="stable")
    record = dataclasses.replace(
        record, face_ids=new[order], face_boxes=record.face_boxes[order],
        face_weight=record.face_weight[order], face_centre=record.face_centre[order],
        member_box=record.member_box[order], member=tuple(record.member[k] for k in order))
    return record, faces


def join_records(parts: list[dict]) -> tuple[list, list[list]]:
    """The records and faces of the whole video from its segments' (in order).

    Each part holds `emit` (a, b), `records` (its CompactFrames for frames a..b-1) and `faces`
    (frame -> faces for every frame it perceived, its warm-up included). The first segment's
    track ids are kept; each later segment's tracks take the ids of the tracks they match in the
    frames it shares with the segment before (`match_tracks`), and new ids otherwise.
    """
    records: list = []
    faces: list[list] = []
    prev: dict[int, list] = {}
    next_id = 0
    for k, part in enumerate(parts):
        a, b = part["emit"]
        if len(part["records"]) != b - a:
            raise ValueError(f"segment {k} holds {len(part['records'])} records for frames "
                             f"{a}-{b - 1}")
        if a != len(records):
            raise ValueError(f"segment {k} starts at frame {a}, not {len(records)}")
        seen = {int(f[0]) for fs in part["faces"].values() for f in fs}
        if k == 0:
            ids = {t: t for t in seen}
        else:
            matched = match_tracks(prev, part["faces"])
            ids = {}
            for t in sorted(seen):
                if t in matched:
                    ids[t] = matched[t]
                else:
                    ids[t] = next_id
                    next_id += 1
        next_id = max([next_id, *(v + 1 for v in ids.values())])
        prev = {}
        for i, rec in enumerate(part["records"]):
            f = a + i
            rec, fs = relabel(rec, part["faces"].get(f, []), ids)
            records.append(rec)
            faces.append(fs)
            prev[f] = fs
    return records, faces
