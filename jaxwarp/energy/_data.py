"""Per-frame data for the energy, and the padded block the solver works on.

`FrameData` is what perception leaves for one frame, reduced to the mesh: the stereographic target,
each face's region as vertex weights, and the line pieces (a few hundred kB). `CompactFrame` is
the same kept small (a few kB: no stereographic mesh, the segments instead of the pieces, the
membership cropped), which a long video keeps for every frame; `expand` gives the `FrameData`
back. `stack_block` pads T frames, F face slots and S line pieces to static sizes and folds the
weights in (`_weights`: normalised per face, per unit area and per unit of line length, and the
line taper near faces): that is the `Block` pytree the residuals and the solver see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._config import Config
from ..projection import stereographic_mesh, uniform_grid
from ._lines import split_segments
from ._weights import (accel_weight, face_scale_weights, face_vertex_weights, line_piece_weights,
                       temporal_weight)

__all__ = ["FrameData", "frame_data", "CompactFrame", "compact", "compact_frame", "expand",
           "as_frame_data", "check_segments", "Block", "stack_block", "rows_bucket",
           "validate_boxes", "bucket", "face_weight", "region_centre"]


def face_weight(box, width: int, height: int) -> float:
    """w_k = tanh(2 r_k / r_max) of Eq. face_term: r_k is the distance of the box's centre
    (x0, y0, x1, y1) from the frame's centre and r_max half the frame's diagonal."""
    x0, y0, x1, y1 = box
    r_k = math.hypot(0.5 * (x0 + x1) - 0.5 * width, 0.5 * (y0 + y1) - 0.5 * height)
    return math.tanh(2.0 * r_k / (0.5 * math.hypot(width, height)))


def region_centre(member: np.ndarray, stereo: np.ndarray) -> np.ndarray:
    """A face region's centre on the stereographic mesh: the membership-weighted mean of
    `stereo` (R, C, 2) over `member` (R, C); the centre its similarity turns about."""
    return (member[..., None] * stereo).sum(axis=(0, 1)) / member.sum()


@dataclass(frozen=True)
class FrameData:
    """One frame's energy data on the mesh (numpy, float64).

    Attributes:
        focal: focal length in px of this frame.
        stereo: (R, C, 2) the stereographic mesh M_u (Eq. stereo) of the source grid.
        face_ids: (F,) track ids.
        face_boxes: (F, 4) the detector boxes as given (clipped to the frame).
        face_member: (F, R, C) in [0, 1]: how much vertex i belongs to face k's region
            (the 2x box intersected with the subject mask; the ellipse inscribed in the detector
            box counts as mask).
        face_weight: (F,) the per-face weight w_k = tanh(2 r_k / r_max) of Eq. face_term.
        face_centre: (F, 2) the centre u_bar_k of the face's region on the stereographic mesh; the
            similarity is written about it.
        line_quad, line_coef, line_normal: (S, 2) int, (S, 4), (S, 2) line pieces (see
            `split_segments`).
        line_mid: (S, 2) each piece's midpoint in px (for the line taper near faces), or None
            where unknown (then the taper cannot be applied).
    """

    focal: float
    stereo: np.ndarray
    face_ids: np.ndarray
    face_boxes: np.ndarray
    face_member: np.ndarray
    face_weight: np.ndarray
    face_centre: np.ndarray
    line_quad: np.ndarray
    line_coef: np.ndarray
    line_normal: np.ndarray
    line_mid: np.ndarray | None = None

    @property
    def num_faces(self) -> int:
        return int(self.face_ids.shape[0])

    @property
    def num_pieces(self) -> int:
        return int(self.line_quad.shape[0])

    @property
    def pieces_per_quad(self) -> int:
        """The most line pieces in any one quad (0 without lines)."""
        if not self.num_pieces:
            return 0
        _, counts = np.unique(self.line_quad[:, 0] * 1_000_003 + self.line_quad[:, 1],
                              return_counts=True)
        return int(counts.max())


def validate_boxes(faces, height: int, width: int, where: str = "") -> list:
    """Check and clip `(track_id, x0, y0, x1, y1)` boxes; boxes fully outside are dropped.

    Track ids are integers (an integral float such as 3.0 counts; 1.7 is an error, so that 1.7
    and 1.2 cannot both become 1), and one frame cannot hold the same id twice.
    """
    out = []
    seen: set[int] = set()
    for face in faces:
        if len(face) != 5:
            raise ValueError(f"face{where} must be (track_id, x0, y0, x1, y1), got {face!r}")
        tid, x0, y0, x1, y1 = face
        try:
            whole = (not isinstance(tid, (bool, np.bool_, str, bytes))
                     and float(tid) == int(float(tid)))
        except (TypeError, ValueError, OverflowError):
            whole = False
        if not whole:
            raise ValueError(f"track id{where} must be an integer, got {tid!r} in {face!r}")
        tid = int(float(tid))
        if tid in seen:
            raise ValueError(f"two faces{where} have track id {tid}: a track id names one face "
                             f"in a frame")
        seen.add(tid)
        vals = np.array([x0, y0, x1, y1], dtype=np.float64)
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"face box{where} has non-finite coordinates: {face!r}")
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"face box{where} needs x1 > x0 and y1 > y0, got {face!r}")
        cx0, cy0 = max(x0, 0.0), max(y0, 0.0)
        cx1, cy1 = min(x1, float(width)), min(y1, float(height))
        if cx1 <= cx0 or cy1 <= cy0:
            continue
        out.append((int(tid), float(cx0), float(cy0), float(cx1), float(cy1)))
    return out


def _region_membership(box, mask_integral, grid, cfg: Config) -> np.ndarray:
    """Membership (R, C) of every vertex in the face region (2x box, intersected with the mask).

    With `region_softness` 0 a vertex belongs (1) when it lies in the enlarged box and on the mask.
    Otherwise the membership is the fraction of the vertex's dual cell (its neighbourhood of
    softness x one cell) covered by box-and-mask, which moves smoothly as the face moves.
    """
    _, x0, y0, x1, y1 = box
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    hw, hh = 0.5 * cfg.face_expand * (x1 - x0), 0.5 * cfg.face_expand * (y1 - y0)
    bx0, bx1 = max(cx - hw, 0.0), min(cx + hw, float(cfg.width))
    by0, by1 = max(cy - hh, 0.0), min(cy + hh, float(cfg.height))
    gx, gy = grid[..., 0], grid[..., 1]
    if cfg.region_softness <= 0:
        inside = (gx >= bx0) & (gx <= bx1) & (gy >= by0) & (gy <= by1)
        if mask_integral is None:
            return inside.astype(np.float64)
        # sample the mask at the vertex's pixel
        ii = mask_integral
        j = np.clip(np.floor(gx).astype(int), 0, cfg.width - 1)
        i = np.clip(np.floor(gy).astype(int), 0, cfg.height - 1)
        on = (ii[i + 1, j + 1] - ii[i, j + 1] - ii[i + 1, j] + ii[i, j]) > 0
        return (inside & on).astype(np.float64)
    hx, hy = cfg.cell
    s = cfg.region_softness
    ax0 = np.maximum(gx - 0.5 * s * hx, bx0)
    ax1 = np.minimum(gx + 0.5 * s * hx, bx1)
    ay0 = np.maximum(gy - 0.5 * s * hy, by0)
    ay1 = np.minimum(gy + 0.5 * s * hy, by1)
    cell_area = (s * hx) * (s * hy)
    valid = (ax1 > ax0) & (ay1 > ay0)
    if mask_integral is None:
        area = np.where(valid, (ax1 - ax0) * (ay1 - ay0), 0.0)
        return np.clip(area / cell_area, 0.0, 1.0)
    # mask area inside each rectangle, from the integral image, at pixel resolution
    ii = mask_integral
    c0 = np.clip(np.round(ax0).astype(int), 0, cfg.width)
    c1 = np.clip(np.round(ax1).astype(int), 0, cfg.width)
    r0 = np.clip(np.round(ay0).astype(int), 0, cfg.height)
    r1 = np.clip(np.round(ay1).astype(int), 0, cfg.height)
    area = ii[r1, c1] - ii[r0, c1] - ii[r1, c0] + ii[r0, c0]
    area = np.where(valid & (c1 > c0) & (r1 > r0), area, 0.0)
    return np.clip(area / cell_area, 0.0, 1.0)


def check_segments(lines) -> np.ndarray:
    """Line segments as an (L, 4) float64 array of x0, y0, x1, y1 (None: no lines)."""
    if lines is None:
        return np.zeros((0, 4))
    lines = np.asarray(lines, dtype=np.float64)
    if lines.ndim != 2 or lines.shape[1] != 4:
        raise ValueError(f"lines must be an (L, 4) array of x0, y0, x1, y1, got shape {lines.shape}")
    return lines


def frame_data(cfg: Config, focal: float, faces=None, mask=None, lines=None) -> FrameData:
    """Reduce one frame's faces, subject mask and lines to mesh-level energy data.

    Args:
        cfg: the resolved configuration (frame size, mesh size, weights).
        focal: focal length in px of this (perspective) frame.
        faces: list of `(track_id, x0, y0, x1, y1)` detector boxes, or None.
        mask: (H, W) bool subject mask, or None (the whole 2x box is the face region).
        lines: (L, 4) segments `x0, y0, x1, y1`, or None.
    """
    focal = float(focal)
    if not (math.isfinite(focal) and focal > 0):
        raise ValueError(f"focal must be a finite number of pixels > 0, got {focal!r}")
    H, W = cfg.height, cfg.width
    grid = uniform_grid(H, W, cfg.rows, cfg.cols)
    stereo = stereographic_mesh(grid, H, W, focal)
    boxes = validate_boxes(faces or [], H, W)
    ii = None
    if mask is not None and boxes:
        mask = np.asarray(mask)
        if mask.shape != (H, W):
            raise ValueError(f"mask must be (H, W) = {(H, W)}, got {mask.shape}")
        # The ellipse inscribed in the detector box is face: fill it into the mask, so that holes
        # a segmenter leaves inside a face (eyes, glasses) do not punch holes in its region.
        mask = np.ascontiguousarray(mask, dtype=np.uint8)
        for _, x0, y0, x1, y1 in boxes:
            centre = (int(round(4 * (x0 + x1) / 2 - 2)), int(round(4 * (y0 + y1) / 2 - 2)))
            axes = (int(round(4 * (x1 - x0) / 2)), int(round(4 * (y1 - y0) / 2)))
            cv2.ellipse(mask, centre, axes, 0, 0, 360, 1, -1, lineType=cv2.LINE_8, shift=2)
        ii = cv2.integral(mask).astype(np.float64)
    ids, kept, members, weights, centres = [], [], [], [], []
    for box in boxes:
        m = _region_membership(box, ii, grid, cfg)
        if m.sum() < 3.0:  # a similarity needs a few vertices; a sliver of a face is left alone
            continue
        ids.append(box[0])
        kept.append(box[1:])
        members.append(m)
        weights.append(face_weight(box[1:], W, H))
        centres.append(region_centre(m, stereo))
    quad, coef, normal, mid = split_segments(check_segments(lines), H, W, cfg.rows, cfg.cols,
                                             midpoints=True)
    F = len(ids)
    return FrameData(
        focal=focal,
        stereo=stereo,
        face_ids=np.array(ids, dtype=np.int64),
        face_boxes=np.array(kept, dtype=np.float64).reshape(F, 4),
        face_member=np.array(members, dtype=np.float64).reshape(F, cfg.rows, cfg.cols),
        face_weight=np.array(weights, dtype=np.float64),
        face_centre=np.array(centres, dtype=np.float64).reshape(F, 2),
        line_quad=quad,
        line_coef=coef,
        line_normal=normal,
        line_mid=mid,
    )


@dataclass(frozen=True)
class CompactFrame:
    """One frame's energy data kept small, for the first pass over a long video (full mode).

    Everything `FrameData` holds, less what is large or cheap to recompute: the stereographic
    mesh (recomputed from the focal), the line pieces (recomputed from the segments with
    `split_segments`) and the zeros of each face's membership (only its bounding crop is kept).
    `expand` turns it back into the `FrameData`.

    Attributes:
        focal, face_ids, face_boxes, face_weight, face_centre: as in `FrameData`.
        member_box: (F, 4) int32 rows r0:r1 and cols c0:c1 of face k's nonzero membership.
        member: F float32 crops, face k's `face_member[k, r0:r1, c0:c1]`.
        lines: (L, 4) float32 line segments x0, y0, x1, y1.
    """

    focal: float
    face_ids: np.ndarray
    face_boxes: np.ndarray
    face_weight: np.ndarray
    face_centre: np.ndarray
    member_box: np.ndarray
    member: tuple
    lines: np.ndarray

    @property
    def num_faces(self) -> int:
        return int(self.face_ids.shape[0])

    @property
    def nbytes(self) -> int:
        """The bytes of its arrays."""
        arrays = [self.face_ids, self.face_boxes, self.face_weight, self.face_centre,
                  self.member_box, self.lines, *self.member]
        return int(sum(a.nbytes for a in arrays))


def _nonzero_crop(m: np.ndarray) -> tuple[int, int, int, int]:
    """(r0, r1, c0, c1): the smallest rectangle holding every nonzero of m (empty: all 0)."""
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if not rows.size:
        return 0, 0, 0, 0
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def compact(fd: FrameData, lines=None) -> CompactFrame:
    """The `CompactFrame` of `fd`, whose line pieces came from the segments `lines` (L, 4)."""
    boxes = [_nonzero_crop(m) for m in fd.face_member]
    crops = tuple(np.ascontiguousarray(m[r0:r1, c0:c1], dtype=np.float32)
                  for m, (r0, r1, c0, c1) in zip(fd.face_member, boxes))
    return CompactFrame(
        focal=fd.focal, face_ids=fd.face_ids, face_boxes=fd.face_boxes,
        face_weight=fd.face_weight, face_centre=fd.face_centre,
        member_box=np.array(boxes, dtype=np.int32).reshape(-1, 4), member=crops,
        lines=check_segments(lines).astype(np.float32),
    )


def compact_frame(cfg: Config, focal: float, faces=None, mask=None, lines=None) -> CompactFrame:
    """`frame_data`, kept compact: the same arguments, a `CompactFrame` (see `expand`)."""
    lines = check_segments(lines)
    return compact(frame_data(cfg, focal, faces, mask, None), lines)


def expand(cfg: Config, cf: CompactFrame) -> FrameData:
    """The `FrameData` of a `CompactFrame`: the stereographic mesh from the focal, the membership
    from its crops and the line pieces from the segments, as `frame_data` makes them."""
    H, W, R, C = cfg.height, cfg.width, cfg.rows, cfg.cols
    stereo = stereographic_mesh(uniform_grid(H, W, R, C), H, W, cf.focal)
    member = np.zeros((cf.num_faces, R, C))
    for k, ((r0, r1, c0, c1), crop) in enumerate(zip(cf.member_box.tolist(), cf.member)):
        member[k, r0:r1, c0:c1] = crop
    quad, coef, normal, mid = split_segments(cf.lines.astype(np.float64), H, W, R, C,
                                             midpoints=True)
    return FrameData(
        focal=cf.focal, stereo=stereo, face_ids=cf.face_ids, face_boxes=cf.face_boxes,
        face_member=member, face_weight=cf.face_weight, face_centre=cf.face_centre,
        line_quad=quad, line_coef=coef, line_normal=normal, line_mid=mid,
    )


def as_frame_data(cfg: Config, frame) -> FrameData:
    """A `FrameData` as it is; a `CompactFrame` expanded."""
    if isinstance(frame, FrameData):
        return frame
    if isinstance(frame, CompactFrame):
        return expand(cfg, frame)
    raise TypeError(f"expected FrameData or CompactFrame, got {type(frame).__name__}")


def bucket(n: int, minimum: int = 1) -> int:
    """The padded size for n items: the next power of two, at least `minimum`."""
    n = max(int(n), int(minimum))
    return 1 << (n - 1).bit_length()


class Block(eqx.Module):
    """T frames of energy data padded to static sizes, with the weights folded in.

    Shapes: R x C vertices, F face slots, K line rows per quad. Padding has zero weight.
    `prev_*` is the mesh and similarities held fixed before frame 0 (window and sequential modes);
    `tlink[0]` and `coh[0]` weight the links to them (0 when there is none).

    `alink` and `prev2_x` are the second-difference term's (`Config.accel`, ours): `alink[t]` is
    lambda_a on the triple t-2, t-1, t, with frames -1 and -2 the meshes `prev_x` and `prev2_x`
    held before the block (0 where a frame of the triple is missing). Both are None when
    lambda_a is 0: the term is then absent, and the solve is the one without it, bit for bit.
    """

    grid: Float[Array, "R C 2"]
    dstereo: Float[Array, "T R C 2"]  # M_u - grid
    fw: Float[Array, "T F R C"]  # lambda_f * w_k * membership (per face: `face_vertex_weights`)
    fcen: Float[Array, "T F 2"]  # u_bar_k
    fscale: Float[Array, "T F"]  # the weight on (a - 1)^2 (`face_scale_weights`), 0 if empty
    fempty: Float[Array, "T F"]  # 1 for an empty slot (its similarity is pinned to identity)
    coh: Float[Array, "T F"]  # lambda_c where slot k holds the same track at t and t-1
    tlink: Float[Array, " T"]  # lambda_t on the link t-1 -> t (`temporal_weight`)
    prev_x: Float[Array, "R C 2"]
    prev_theta: Float[Array, "F 4"]
    line_rows: Float[Array, "T Rq Cq K 8"]  # sqrt(w) * (k kron n) per piece, per quad, with
    # w = lambda_l tau nu (`line_piece_weights`: the taper near faces, per unit of length)
    alink: Float[Array, " T"] | None = None  # lambda_a on the triple t-2, t-1, t (`accel_weight`)
    prev2_x: Float[Array, "R C 2"] | None = None  # the mesh two before frame 0


MAX_ROWS_PER_QUAD = 8


def rows_bucket(frames) -> int:
    """K for a set of frames: enough line rows per quad for all, at most 8 (see `_quad_rows`)."""
    need = max([fd.pieces_per_quad for fd in frames] + [1])
    return bucket(min(need, MAX_ROWS_PER_QUAD))


def _quad_rows(fd: FrameData, rq: int, cq: int, K: int, weight) -> np.ndarray:
    """The line rows g = sqrt(w) k_{l,q} kron n_hat of one frame, grouped by quad: (rq, cq, K, 8).

    `weight` is one w for every piece or (S,) one per piece (`line_piece_weights`). A quad with
    more than K pieces (only when K = 8) is replaced by 8 rows with the same Gram matrix
    sum g g^T (from its eigendecomposition), which is exact: the energy only sees g g^T.
    """
    out = np.zeros((rq, cq, K, 8))
    m = fd.num_pieces
    w = np.broadcast_to(np.asarray(weight, dtype=np.float64), (m,))
    if not m or not np.any(w > 0):
        return out
    g = np.sqrt(w)[:, None] * (fd.line_coef[:, :, None] * fd.line_normal[:, None, :]).reshape(m, 8)
    lin = fd.line_quad[:, 0] * cq + fd.line_quad[:, 1]
    order = np.argsort(lin, kind="stable")
    lin, g = lin[order], g[order]
    uniq, start, counts = np.unique(lin, return_index=True, return_counts=True)
    slot = np.arange(m) - np.repeat(start, counts)
    small = np.repeat(counts <= K, counts)
    flat = out.reshape(rq * cq, K, 8)
    flat[lin[small], slot[small]] = g[small]
    for q, s0, c in zip(uniq[counts > K], start[counts > K], counts[counts > K]):
        gram = g[s0:s0 + c].T @ g[s0:s0 + c]
        lam, vec = np.linalg.eigh(gram)
        flat[q, :8] = (np.sqrt(np.clip(lam, 0, None))[:, None] * vec.T)
    return out


def stack_block(cfg: Config, frames: list, slots: list[dict], T: int, F: int, K: int, *,
                prev_x=None, prev_theta=None, prev_tracks: dict | None = None, prev2_x=None,
                temporal: bool = True, lines: bool = True, dtype=jnp.float32) -> Block:
    """Pad `frames` (a list of <= T `FrameData`) into a `Block`.

    Args:
        slots: per frame, a dict track_id -> slot index in [0, F).
        T, F, K: the padded frames, face slots and line rows per quad (`rows_bucket`).
        prev_x, prev_theta: displacement (R, C, 2) and similarities (F, 4) held fixed before
            frame 0, or None. `prev_tracks` maps track_id -> slot for `prev_theta`.
        prev2_x: displacement (R, C, 2) held two frames before frame 0, or None; only the
            second-difference term (`Config.accel` > 0) reads it, and only with `prev_x`.
        temporal: False drops the temporal and coherence terms (per-frame mode).
        lines: False drops the line term (per-frame mode: Shih et al. have none).
    """
    R, C = cfg.rows, cfg.cols
    n = len(frames)
    if n > T:
        raise ValueError(f"{n} frames do not fit a block of {T}")
    grid = uniform_grid(cfg.height, cfg.width, R, C)
    # The two big arrays are filled in the block's dtype (each frame rounded as it is written,
    # the same values as rounding at the end), so no float64 copy of the block is ever held.
    big = np.dtype(dtype)
    dstereo = np.zeros((T, R, C, 2))
    fw = np.zeros((T, F, R, C), dtype=big)
    fcen = np.zeros((T, F, 2))
    fscale = np.zeros((T, F))
    fempty = np.ones((T, F))
    coh = np.zeros((T, F))
    tlink = np.zeros(T)
    rq, cq = R - 1, C - 1
    line_rows = np.zeros((T, rq, cq, K, 8), dtype=big)
    use_lines = lines and cfg.line > 0
    w_time = temporal_weight(cfg)
    track_at = []
    for t, fd in enumerate(frames):
        dstereo[t] = fd.stereo - grid
        owner = {}
        face_w, scale_w = face_vertex_weights(fd, cfg), face_scale_weights(fd, cfg)
        for k, tid in enumerate(fd.face_ids.tolist()):
            s = slots[t][tid]
            w = face_w[k]
            if not np.any(w > 0):  # e.g. a face at the exact centre: w_k = 0, nothing to correct
                continue
            fw[t, s] = w
            fcen[t, s] = fd.face_centre[k]
            fscale[t, s] = scale_w[k]
            fempty[t, s] = 0.0
            owner[s] = tid
        track_at.append(owner)
        if not use_lines:
            continue
        if min(fd.pieces_per_quad, MAX_ROWS_PER_QUAD) > K:
            raise ValueError(f"{fd.pieces_per_quad} line pieces in a quad do not fit K = {K}")
        line_rows[t] = _quad_rows(fd, rq, cq, K, line_piece_weights(fd, cfg, grid))
    if temporal:
        for t in range(1, n):
            tlink[t] = w_time
            for s, tid in track_at[t].items():
                if track_at[t - 1].get(s) == tid:
                    coh[t, s] = cfg.coherence
        if prev_x is not None and n:
            tlink[0] = w_time
            if prev_tracks:
                for s, tid in track_at[0].items():
                    if prev_tracks.get(tid) == s:
                        coh[0, s] = cfg.coherence
    alink = None
    if temporal and cfg.accel > 0:
        # the triple t-2, t-1, t for t = 2 .. n-1 in the block; t = 1 needs prev_x, t = 0 both
        alink = np.zeros(T)
        w_acc = accel_weight(cfg)
        alink[2:n] = w_acc
        if prev_x is not None and n >= 2:
            alink[1] = w_acc
        if prev_x is not None and prev2_x is not None and n:
            alink[0] = w_acc
        prev2_x = np.zeros((R, C, 2)) if prev2_x is None else prev2_x
    else:
        prev2_x = None
    if prev_x is None:
        prev_x = np.zeros((R, C, 2))
    if prev_theta is None:
        prev_theta = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (F, 1))
    # converted on the host: a conversion on the device would compile for every new shape
    as_f = lambda a: jax.device_put(np.asarray(a, dtype=np.dtype(dtype)))  # noqa: E731
    return Block(
        grid=as_f(grid), dstereo=as_f(dstereo), fw=as_f(fw), fcen=as_f(fcen),
        fscale=as_f(fscale), fempty=as_f(fempty), coh=as_f(coh), tlink=as_f(tlink),
        prev_x=as_f(prev_x), prev_theta=as_f(prev_theta),
        line_rows=as_f(line_rows),
        alink=None if alink is None else as_f(alink),
        prev2_x=None if prev2_x is None else as_f(prev2_x),
    )
