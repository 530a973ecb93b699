"""Synthetic wide-angle clips with exact ground truth: `render_scene` and the demo's `make_scene`.

Everything a test or a metric needs comes back exactly: the face boxes (around each head's
silhouette, or as a face detector draws them) and silhouettes, the wall's visible straight
segments (as a line detector would report them), 3-D landmarks on each head's camera-facing cap
projected to the image and their stereographic image, and dense samples along the wall lines.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..energy._lines import clip_segment
from ..projection import focal_from_fov, stereographic_points
from ._render import (
    HEAD_RADIUS,
    _make_wall,
    _project,
    _render_head,
    _render_wall,
    _sample_segment,
    _silhouette_radius,
    _to_image,
    _visible_pieces,
    _Wall,
    _wall_segments_q,
    cap_landmarks,
    sphere_silhouette,
)
from ._textures import head_texture

__all__ = ["Scene", "make_scene", "render_scene", "detector_box", "DETECTOR_BOX"]

# A face detector's box against the head's silhouette box (width, height, offset of the centre
# down, in units of the silhouette box): the shipped CenterFace on these sphere heads, 126
# detections over seven textures, 50 - 160 px heads at 1024x768, 105 deg: median 0.68 of the
# width (0.62 - 0.74 by texture) and 0.79 of the height, centred 0.03 of the height lower. (On
# heads with hair and shoulders the inner face is a smaller part of the head, about 0.55 x 0.65.)
DETECTOR_BOX = (0.68, 0.79, 0.03)


@dataclass
class Scene:
    """A rendered clip and its ground truth. N frames, K heads, P landmarks per head.

    frames (N, H, W, 3) uint8 RGB (a read-only zero array when rendered with pixels=False); focal:
    px, a float or (N,) with zoom; faces: N lists of (track_id, x0, y0, x1, y1) boxes (around each
    head's silhouette, or detector-like: see `render_scene`), clipped to the frame, omitted when
    the head's centre is out of view or its box was dropped; masks (N, H, W) bool silhouettes;
    lines: N arrays (L, 4) of visible wall segments (x0, y0, x1, y1); landmarks (N, K, P, 2) the
    perspective image of 3-D points on each head's camera-facing cap; stereo_landmarks their
    `stereographic_points`; head_radius (N, K) px, the area-equivalent radius sqrt(a b) of the
    silhouette ellipse; head_centres (N, K, 2) the projected sphere centres; visible (N, K);
    line_points: N lists of (S, 2) samples about 1 px apart along each long wall line inside the
    frame (occluded parts included); head_positions (N, K, 3) sphere centres in metres; dropped
    (N, K) bool: visible heads whose box was dropped on purpose; name: where it came from.
    """

    frames: np.ndarray
    focal: float | np.ndarray
    faces: list[list[tuple[int, float, float, float, float]]]
    masks: np.ndarray
    lines: list[np.ndarray]
    landmarks: np.ndarray
    stereo_landmarks: np.ndarray
    head_radius: np.ndarray
    head_centres: np.ndarray
    visible: np.ndarray
    line_points: list[list[np.ndarray]]
    head_positions: np.ndarray
    fps: float = 24.0
    dropped: np.ndarray | None = None
    name: str = ""

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def height(self) -> int:
        return int(self.frames.shape[1])

    @property
    def width(self) -> int:
        return int(self.frames.shape[2])

    def focal_at(self, n: int) -> float:
        """The focal length of frame n, px."""
        return float(np.broadcast_to(self.focal, (self.n_frames,))[n])


def detector_box(sil_box, shape=DETECTOR_BOX, jitter=(0.0, 0.0, 0.0, 0.0)):
    """A detector-like face box from a head's silhouette box (x0, y0, x1, y1), unclipped.

    With w, h the silhouette box's size and (cx, cy) its centre, shape = (sw, sh, dy) and jitter
    (ex, ey, ew, eh) in units of w and h: centre (cx + ex w, cy + (dy + ey) h), size
    (sw (1 + ew) w, sh (1 + eh) h).
    """
    x0, y0, x1, y1 = (float(v) for v in sil_box)
    sw, sh, dy = shape
    ex, ey, ew, eh = jitter
    w, h = x1 - x0, y1 - y0
    cx, cy = 0.5 * (x0 + x1) + ex * w, 0.5 * (y0 + y1) + (dy + ey) * h
    hw, hh = 0.5 * sw * (1 + ew) * w, 0.5 * sh * (1 + eh) * h
    return cx - hw, cy - hh, cx + hw, cy + hh


def render_scene(
    width: int,
    height: int,
    focals: np.ndarray,
    wall: _Wall,
    positions: np.ndarray,
    *,
    textures=None,
    dropped: np.ndarray | None = None,
    boxes: str = "silhouette",
    box_jitter: float = 0.0,
    line_min_length: float | None = None,
    zoom: bool | None = None,
    pixels: bool = True,
    seed: int = 0,
    fps: float = 24.0,
    name: str = "",
) -> Scene:
    """Render a clip of heads at `positions` (N, K, 3) metres in front of `wall` (see `Scene`).

    focals (N,) px per frame (the wall was made for focals[0]: a frame with focal f sees it zoomed
    by f / focals[0]); textures: K texture names (`head_texture`; default "face"); dropped (N, K)
    bool: boxes left out (ground truth kept); boxes: "silhouette" (tight around each head's
    silhouette) or "detector" (`detector_box`, with a per-frame jitter of `box_jitter` times the
    head's size, drawn from `seed`); pixels: False skips the RGB frames (masks and geometry only).
    """
    focals = np.asarray(focals, dtype=np.float64).reshape(-1)
    n_frames = focals.shape[0]
    positions = np.asarray(positions, dtype=np.float64).reshape(n_frames, -1, 3)
    heads = positions.shape[1]
    if boxes not in ("silhouette", "detector"):
        raise ValueError(f"boxes must be 'silhouette' or 'detector', got {boxes!r}")
    if textures is None:
        textures = ["face"] * heads
    if len(textures) != heads:
        raise ValueError(f"{len(textures)} textures for {heads} heads")
    texs = [head_texture(t) for t in textures] if pixels else [None] * heads
    if dropped is None:
        dropped = np.zeros((n_frames, heads), bool)
    zooms = focals / focals[0]
    zoomed = bool(np.any(zooms != 1.0)) if zoom is None else bool(zoom)
    scale = min(width, height) / 480.0
    min_len = max(6.0, 10.0 * scale) if line_min_length is None else float(line_min_length)
    jit_rng = np.random.default_rng([2027, int(seed)])
    if pixels:
        frames = np.zeros((n_frames, height, width, 3), np.uint8)
    else:
        frames = np.broadcast_to(np.zeros((1, 1, 1, 3), np.uint8), (n_frames, height, width, 3))
    masks = np.zeros((n_frames, height, width), bool)
    faces: list[list[tuple[int, float, float, float, float]]] = []
    lines: list[np.ndarray] = []
    line_points: list[list[np.ndarray]] = []
    n_lm = len(cap_landmarks(np.array([0.0, 0.0, 1.0]), HEAD_RADIUS))
    landmarks = np.zeros((n_frames, heads, n_lm, 2))
    radius = np.zeros((n_frames, heads))
    centres = np.zeros((n_frames, heads, 2))
    visible = np.zeros((n_frames, heads), bool)
    kernel = np.ones((3, 3), np.uint8)
    wall_img = None
    scratch = np.zeros((height, width, 3), np.float32)
    for n in range(n_frames):
        f = float(focals[n])
        if pixels and (wall_img is None or zoomed):
            wall_img = _render_wall(wall, height, width, float(zooms[n]))
        img = wall_img.copy() if pixels else scratch
        cover = np.zeros((height, width), bool)
        frame_boxes = []
        for k in sorted(range(heads), key=lambda k: -np.linalg.norm(positions[n, k])):
            c = positions[n, k]
            _render_head(img, masks[n], cover, c, f, texs[k])
            centres[n, k] = _project(c, f, height, width)
            radius[n, k] = _silhouette_radius(c, HEAD_RADIUS, f)
            landmarks[n, k] = _project(cap_landmarks(c, HEAD_RADIUS), f, height, width)
            cx, cy = centres[n, k]
            visible[n, k] = 0 <= cx <= width and 0 <= cy <= height
            jitter = jit_rng.normal(0.0, box_jitter, 4) if box_jitter > 0 else np.zeros(4)
            if visible[n, k] and not dropped[n, k]:
                sil = sphere_silhouette(c, HEAD_RADIUS, f, height, width)
                box = (*sil.min(axis=0), *sil.max(axis=0))
                if boxes == "detector":
                    box = detector_box(box, jitter=jitter)
                bx0, by0 = np.clip(box[:2], 0, [width, height])
                bx1, by1 = np.clip(box[2:], 0, [width, height])
                if bx1 > bx0 and by1 > by0:
                    frame_boxes.append((k, float(bx0), float(by0), float(bx1), float(by1)))
        if pixels:
            frames[n] = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        faces.append(sorted(frame_boxes))
        occluded = cv2.dilate(cover.astype(np.uint8), kernel) > 0
        shorts, longs = _wall_segments_q(wall, height, width, float(zooms[n]))
        segs, samples = [], []
        for is_long, group in ((False, shorts), (True, longs)):
            for seg_q in group:
                seg = clip_segment(_to_image(seg_q, float(zooms[n]), height, width), width, height)
                if seg is None:
                    continue
                segs.extend(_visible_pieces(seg, occluded, min_length=min_len))
                if is_long:
                    samples.append(_sample_segment(seg, 1.0))
        lines.append(np.asarray(segs, dtype=np.float64).reshape(-1, 4))
        line_points.append(samples)
    stereo = np.stack(
        [stereographic_points(landmarks[n], height, width, float(focals[n])) for n in range(n_frames)]
    )
    return Scene(
        frames=frames,
        focal=focals.copy() if zoomed else float(focals[0]),
        faces=faces,
        masks=masks,
        lines=lines,
        landmarks=landmarks,
        stereo_landmarks=stereo,
        head_radius=radius,
        head_centres=centres,
        visible=visible,
        line_points=line_points,
        head_positions=positions,
        fps=float(fps),
        dropped=np.asarray(dropped, bool) & visible,
        name=name,
    )


def _corner_paths(
    n_heads: int, n_frames: int, height: int, width: int, motion: float, rng: np.random.Generator
) -> np.ndarray:
    """Image-plane paths (N, K, 2) of the head centres at the reference focal: each head starts in its
    quadrant and moves toward its own corner, p(t) = c + (0.3 + 0.55 motion e(t)) (corner - c) + jitter,
    e(t) = 3 u^2 - 2 u^3 with u = t / (N - 1)."""
    c = np.array([width / 2.0, height / 2.0])
    corners = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
    order = rng.permutation(4)[:n_heads]
    u = np.linspace(0.0, 1.0, n_frames) if n_frames > 1 else np.zeros(1)
    ease = 3 * u**2 - 2 * u**3
    jitter = rng.uniform(-0.04, 0.04, (n_heads, 2)) * [width, height]
    frac = 0.3 + 0.55 * motion * ease
    paths = c + frac[:, None, None] * (corners[order] - c)[None] + jitter[None]
    return paths


def _dropped_boxes(n_heads: int, n_frames: int, rng: np.random.Generator) -> np.ndarray:
    """(N, K) bool: for each head, about one two-frame gap per 20 frames, away from the ends."""
    out = np.zeros((n_frames, n_heads), bool)
    if n_frames < 6:
        return out
    for k in range(n_heads):
        count = max(1, n_frames // 20)
        starts = rng.choice(np.arange(2, n_frames - 3), size=min(count, n_frames - 5), replace=False)
        for s in starts:
            out[s : s + 2, k] = True
    return out


def positions_from_paths(paths: np.ndarray, sizes: np.ndarray, f0: float, height: int,
                         width: int) -> np.ndarray:
    """Sphere centres (N, K, 3) metres from image paths (N, K, 2) at focal f0 and head sizes (K,)
    px across: depth Z = f0 2R / size, X = (x - W/2) Z / f0, Y = (y - H/2) Z / f0."""
    depth = f0 * 2 * HEAD_RADIUS / np.maximum(np.asarray(sizes, np.float64), 1.0)
    n_frames, heads = paths.shape[:2]
    pos = np.zeros((n_frames, heads, 3))
    pos[..., 2] = depth[None]
    pos[..., 0] = (paths[..., 0] - width / 2.0) * depth / f0
    pos[..., 1] = (paths[..., 1] - height / 2.0) * depth / f0
    return pos


def make_scene(
    width: int = 640,
    height: int = 480,
    n_frames: int = 60,
    *,
    fov: float = 105.0,
    heads: int = 3,
    head_size: tuple[float, float] = (60.0, 100.0),
    motion: float = 1.0,
    drop_boxes: bool = False,
    zoom: float = 0.0,
    seed: int = 0,
    fps: float = 24.0,
    boxes: str = "silhouette",
) -> Scene:
    """Render a synthetic wide-angle clip with exact ground truth (see `Scene`): the demo's clip.

    fov: the diagonal field of view (degrees) of frame 0; heads: 0 to 4 spheres, each `head_size` px
    across at 640x480 (scaled by min(W, H)/480), each moving toward its own corner (`motion` 0 keeps
    them in place); drop_boxes: drop a head's box for two consecutive frames now and then (ground
    truth kept); zoom: the focal grows linearly to (1 + zoom) f0 over the clip (focal becomes (N,));
    seed: all randomness; boxes: "silhouette" or "detector" (see `render_scene`). The randomised
    scene suite is `jaxwarp.synthetic.training` (and a held-out set beside it).
    """
    if not 0 <= heads <= 4:
        raise ValueError(f"heads must be 0..4 (one per corner), got {heads}")
    if n_frames < 1 or width < 16 or height < 16:
        raise ValueError("need n_frames >= 1 and an image of at least 16 x 16")
    rng = np.random.default_rng(seed)
    f0 = focal_from_fov(fov, height, width)
    zooms = 1.0 + zoom * (np.linspace(0.0, 1.0, n_frames) if n_frames > 1 else np.zeros(1))
    wall = _make_wall(height, width, rng, pad=0.1 * max(width, height) + 4.0)
    scale = min(width, height) / 480.0
    paths = _corner_paths(heads, n_frames, height, width, motion, rng)
    sizes = rng.uniform(head_size[0], head_size[1], heads) * scale
    pos = positions_from_paths(paths, sizes, f0, height, width)
    dropped = _dropped_boxes(heads, n_frames, rng) if drop_boxes else None
    return render_scene(width, height, f0 * zooms, wall, pos, dropped=dropped, boxes=boxes,
                        zoom=zoom != 0.0, seed=seed, fps=fps, name=f"make_scene(seed={seed})")
