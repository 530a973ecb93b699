"""Synthetic wide-angle clips with real face textures, and their ground truth.

Faces are pasted on a stereographic canvas (conformal, so they keep their shape) and mapped to
the perspective frame, where wide-angle projection stretches them radially at the corners as a
real wide-angle camera does. The background is drawn directly in the perspective frame, so its
straight edges stay straight. Face textures come from scikit-image's sample data: the astronaut
portrait (NASA, public domain) and the 100 face crops of ``skimage.data.lfw_subset``; scikit-image
is a test dependency, imported only when a texture is asked for.

The ground truth per frame is each face's box (the source face box mapped through the warp and
clipped to the frame), the fraction of the face box that is visible (inside the frame and not
occluded), and the subject mask (face mattes, minus occluders).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = [
    "FaceTexture",
    "FaceMotion",
    "Occluder",
    "ClipTruth",
    "astronaut_face",
    "lfw_face",
    "vary_face",
    "line_background",
    "render_clip",
    "perspective_to_stereographic",
    "stereographic_to_perspective",
]

# The astronaut's face box in skimage.data.astronaut() (512x512), CenterFace-style.
_ASTRONAUT_FACE_BOX = (184.0, 60.0, 271.0, 174.0)


@dataclass(frozen=True)
class FaceTexture:
    """An RGB patch with a subject matte and the face box inside it (patch pixels)."""

    rgb: np.ndarray  # (h, w, 3) uint8
    alpha: np.ndarray  # (h, w) float32 in [0, 1]
    box: tuple[float, float, float, float]

    @property
    def face_width(self) -> float:
        return self.box[2] - self.box[0]


@dataclass(frozen=True)
class FaceMotion:
    """A face moving on the stereographic canvas: linear centre and width, present in [start, stop).

    ``centre0``/``centre1`` are the face-box centre at the first and last frame of the clip in
    normalised frame coordinates (0..1 of W and H); ``width0``/``width1`` the face-box width as a
    fraction of min(W, H); ``roll`` the in-plane rotation in degrees.
    """

    texture: FaceTexture
    centre0: tuple[float, float]
    centre1: tuple[float, float]
    width0: float
    width1: float | None = None
    start: int = 0
    stop: int | None = None
    roll: float = 0.0


@dataclass(frozen=True)
class Occluder:
    """A flat box drawn in front of everything during frames [start, stop), normalised coords."""

    box: tuple[float, float, float, float]
    start: int
    stop: int
    colour: tuple[int, int, int] = (60, 90, 160)


@dataclass
class ClipTruth:
    """Ground truth of a rendered clip."""

    boxes: list[dict[int, np.ndarray]] = field(default_factory=list)  # per frame: face index -> box
    visible: list[dict[int, float]] = field(default_factory=list)  # per frame: face index -> fraction
    masks: np.ndarray | None = None  # (N, H, W) bool


def _r0(height: int, width: int, focal: float) -> float:
    d = float(min(width, height))
    return d / (2.0 * math.tan(0.5 * math.atan(d / (2.0 * focal))))


def perspective_to_stereographic(p: np.ndarray, height: int, width: int, focal: float) -> np.ndarray:
    """Perspective frame points (..., 2) to the stereographic canvas (the projection's Eq. stereo)."""
    c = np.array([width / 2.0, height / 2.0])
    rel = np.asarray(p, np.float64) - c
    rp = np.linalg.norm(rel, axis=-1, keepdims=True)
    ru = _r0(height, width, focal) * np.tan(0.5 * np.arctan(rp / focal))
    return c + rel * np.where(rp > 1e-9, ru / np.maximum(rp, 1e-9), _r0(height, width, focal) / (2 * focal))


def stereographic_to_perspective(q: np.ndarray, height: int, width: int, focal: float) -> np.ndarray:
    """The inverse of :func:`perspective_to_stereographic` (for canvas radii below r0)."""
    c = np.array([width / 2.0, height / 2.0])
    rel = np.asarray(q, np.float64) - c
    ru = np.linalg.norm(rel, axis=-1, keepdims=True)
    r0 = _r0(height, width, focal)
    ang = np.minimum(2.0 * np.arctan(ru / r0), math.radians(89.0))
    rp = focal * np.tan(ang)
    return c + rel * np.where(ru > 1e-9, rp / np.maximum(ru, 1e-9), 2 * focal / r0)


def _ellipse_matte(h: int, w: int, box: tuple[float, float, float, float], shoulders: bool) -> np.ndarray:
    """A soft head (and shoulders) matte around a face box, float32 in [0, 1]."""
    m = np.zeros((h, w), np.uint8)
    x0, y0, x1, y1 = box
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    fw, fh = x1 - x0, y1 - y0
    cv2.ellipse(m, (int(cx), int(cy - 0.12 * fh)), (int(0.68 * fw), int(0.72 * fh)), 0, 0, 360, 255, -1)
    if shoulders:
        pts = np.array([[cx - 0.35 * fw, cy + 0.4 * fh], [cx + 0.35 * fw, cy + 0.4 * fh],
                        [cx + 1.6 * fw, h - 1], [cx - 1.6 * fw, h - 1]], np.int32)
        cv2.fillPoly(m, [pts], 255)
    m = cv2.GaussianBlur(m, (0, 0), max(1.0, 0.03 * fw))
    return m.astype(np.float32) / 255.0


def astronaut_face() -> FaceTexture:
    """Head and shoulders of ``skimage.data.astronaut()`` (public domain) with a subject matte.

    The matte is the shipped selfie-segmentation network's output on the full-resolution
    portrait (square model), limited to a soft head-and-shoulders region.
    """
    from skimage import data  # noqa: PLC0415 - test dependency

    from ..perception._segment import SubjectSegmenter  # noqa: PLC0415

    img = data.astronaut()
    prob = SubjectSegmenter(model="square", mediapipe_resize=True).probability(img)
    prob = cv2.resize(prob, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_LINEAR)
    x0, y0, x1, y1 = 60, 0, 400, 360
    crop = np.ascontiguousarray(img[y0:y1, x0:x1])
    b = _ASTRONAUT_FACE_BOX
    box = (b[0] - x0, b[1] - y0, b[2] - x0, b[3] - y0)
    region = _ellipse_matte(crop.shape[0], crop.shape[1], box, shoulders=True)
    person = np.clip((prob[y0:y1, x0:x1] - 0.3) / 0.4, 0.0, 1.0).astype(np.float32)
    # Fade out towards the crop's bottom edge so the cut is not a straight line.
    fade = np.clip((crop.shape[0] - 1 - np.arange(crop.shape[0])) / 20.0, 0.0, 1.0)[:, None]
    return FaceTexture(crop, (person * region * fade).astype(np.float32), box)


def lfw_face(index: int, size: int = 100) -> FaceTexture:
    """Face ``index`` (0..99) of ``skimage.data.lfw_subset()``, upsampled to ``size`` px, grey."""
    from skimage import data  # noqa: PLC0415

    if not 0 <= index < 100:
        raise ValueError("lfw_subset holds 100 faces (indices 0..99)")
    g = (data.lfw_subset()[index] * 255).astype(np.uint8)
    g = cv2.resize(g, (size, size), interpolation=cv2.INTER_CUBIC)
    rgb = cv2.cvtColor(g, cv2.COLOR_GRAY2RGB)
    box = (0.12 * size, 0.08 * size, 0.88 * size, 0.98 * size)
    alpha = np.ones((size, size), np.float32)
    return FaceTexture(rgb, alpha, box)


def vary_face(tex: FaceTexture, seed: int, flip: bool | None = None) -> FaceTexture:
    """A photometric variant of a texture: optional mirror, colour balance, gain and gamma."""
    rng = np.random.default_rng(seed)
    rgb, alpha, (x0, y0, x1, y1) = tex.rgb, tex.alpha, tex.box
    if flip if flip is not None else bool(rng.integers(0, 2)):
        w = rgb.shape[1]
        rgb, alpha, (x0, x1) = rgb[:, ::-1], alpha[:, ::-1], (w - x1, w - x0)
    f = rgb.astype(np.float32) / 255.0
    f = f ** rng.uniform(0.8, 1.25) * rng.uniform(0.75, 1.15) * rng.uniform(0.85, 1.15, size=3)
    out = np.clip(f * 255.0, 0, 255).astype(np.uint8)
    return FaceTexture(np.ascontiguousarray(out), np.ascontiguousarray(alpha), (x0, y0, x1, y1))


def line_background(height: int, width: int, seed: int = 0, margin: int = 64) -> np.ndarray:
    """A room-like RGB background with straight edges (frames, shelves, tiles), (H+2m, W+2m, 3)."""
    rng = np.random.default_rng(seed)
    H, W = height + 2 * margin, width + 2 * margin
    low = rng.uniform(0, 1, (max(2, H // 64), max(2, W // 64), 3)).astype(np.float32)
    img = cv2.resize(low, (W, H), interpolation=cv2.INTER_CUBIC)
    img = (120 + 60 * img).clip(0, 255).astype(np.uint8)
    noise = rng.normal(0, 4, (H, W, 1)).astype(np.float32)
    img = np.clip(img.astype(np.float32) + noise, 0, 255).astype(np.uint8)
    s = min(H, W) / 768.0
    th = max(2, int(round(3 * s)))
    for _ in range(7):  # picture frames and windows
        w, h = rng.uniform(0.08, 0.25) * W, rng.uniform(0.08, 0.3) * H
        x, y = rng.uniform(0, W - w), rng.uniform(0, H - h)
        col = tuple(int(c) for c in rng.integers(0, 256, 3))
        cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), col, th, cv2.LINE_AA)
        inner = tuple(int(c) for c in rng.integers(0, 256, 3))
        cv2.rectangle(img, (int(x + 3 * th), int(y + 3 * th)), (int(x + w - 3 * th), int(y + h - 3 * th)),
                      inner, -1, cv2.LINE_AA)
    for _ in range(6):  # shelves and door edges, some slanted
        ang = rng.choice([0.0, 90.0, rng.uniform(-40, 40)])
        length = rng.uniform(0.2, 0.6) * min(W, H)
        cx, cy = rng.uniform(0.1, 0.9) * W, rng.uniform(0.1, 0.9) * H
        dx, dy = 0.5 * length * math.cos(math.radians(ang)), 0.5 * length * math.sin(math.radians(ang))
        col = tuple(int(c) for c in rng.integers(0, 80, 3))
        cv2.line(img, (int(cx - dx), int(cy - dy)), (int(cx + dx), int(cy + dy)), col, th + 1, cv2.LINE_AA)
    return img


def _face_roi(motion: FaceMotion, t: float, height: int, width: int, focal: float):
    """Canvas placement of a face at time t (0..1): centre, scale (canvas px per patch px), roll."""
    tex = motion.texture
    c0, c1 = np.array(motion.centre0), np.array(motion.centre1)
    centre = (c0 + (c1 - c0) * t) * np.array([width, height])
    w1 = motion.width1 if motion.width1 is not None else motion.width0
    face_w = (motion.width0 + (w1 - motion.width0) * t) * min(width, height)
    return centre, face_w / tex.face_width


def render_clip(
    height: int,
    width: int,
    motions: list[FaceMotion],
    n_frames: int,
    fov_deg: float = 100.0,
    occluders: tuple[Occluder, ...] = (),
    pan: tuple[float, float] = (0.0, 0.0),
    seed: int = 0,
    shake: float = 0.0,
) -> tuple[np.ndarray, ClipTruth]:
    """Render an RGB uint8 clip (N, H, W, 3) and its :class:`ClipTruth`.

    ``pan`` moves the background by (dx, dy) pixels per frame. Face positions follow each
    :class:`FaceMotion` on the stereographic canvas of a camera with diagonal ``fov_deg``.
    ``shake`` (pixels) adds hand-held camera shake, an AR(1) jitter of the whole frame (faces
    and background) with that per-frame standard deviation.
    """
    focal = 0.5 * math.hypot(width, height) / math.tan(math.radians(fov_deg) / 2)
    margin = 64
    bg = line_background(height, width, seed=seed, margin=margin)
    frames = np.empty((n_frames, height, width, 3), np.uint8)
    truth = ClipTruth(masks=np.zeros((n_frames, height, width), bool))
    rng = np.random.default_rng(seed + 1000)
    jitter = np.zeros((n_frames, 2))
    for k in range(1, n_frames):
        jitter[k] = 0.8 * jitter[k - 1] + rng.normal(0.0, shake, 2)
    for k in range(n_frames):
        t = k / max(1, n_frames - 1)
        tx, ty = -margin - pan[0] * k + jitter[k, 0], -margin - pan[1] * k + jitter[k, 1]
        m = np.float32([[1, 0, tx], [0, 1, ty]])
        frame = cv2.warpAffine(bg, m, (width, height), flags=cv2.INTER_LINEAR).astype(np.float32)
        alpha_all = np.zeros((height, width), np.float32)
        boxes: dict[int, np.ndarray] = {}
        visible: dict[int, float] = {}
        face_masks: dict[int, np.ndarray] = {}
        layers: list[tuple[int, tuple[slice, slice], np.ndarray]] = []  # drawing order, for occlusion
        for i, mo in enumerate(motions):
            stop = mo.stop if mo.stop is not None else n_frames
            if not (mo.start <= k < stop):
                continue
            tex = mo.texture
            centre, scale = _face_roi(mo, t, height, width, focal)
            centre = centre + jitter[k]
            ph, pw = tex.rgb.shape[:2]
            bx = np.array(tex.box)
            box_c = np.array([(bx[0] + bx[2]) / 2, (bx[1] + bx[3]) / 2])
            # The patch's footprint on the canvas, then in the frame (padded by a few pixels).
            corners = np.array([[0, 0], [pw, 0], [pw, ph], [0, ph]], np.float64)
            rad = math.radians(mo.roll)
            rot = np.array([[math.cos(rad), -math.sin(rad)], [math.sin(rad), math.cos(rad)]])
            canvas_pts = centre + ((corners - box_c) * scale) @ rot.T
            steps = np.linspace(0.0, 1.0, 9)[:, None]
            edge = np.concatenate([canvas_pts[j] + (canvas_pts[(j + 1) % 4] - canvas_pts[j]) * steps
                                   for j in range(4)])
            fp = stereographic_to_perspective(edge, height, width, focal)
            x0, y0 = np.floor(fp.min(0)).astype(int) - 2
            x1, y1 = np.ceil(fp.max(0)).astype(int) + 2
            gx0, gy0 = max(x0, 0), max(y0, 0)
            gx1, gy1 = min(x1, width), min(y1, height)
            # Face-box area over the whole (unclipped) footprint, to know how much lies outside.
            fy, fx = np.mgrid[y0:y1, x0:x1]
            pts = np.stack([fx + 0.5, fy + 0.5], -1).reshape(-1, 2)
            q = perspective_to_stereographic(pts, height, width, focal)
            u = ((q - centre) @ rot) / scale + box_c  # patch coordinates (jaxwarp convention)
            u = u.reshape(y1 - y0, x1 - x0, 2).astype(np.float32) - 0.5
            in_box = ((u[..., 0] + 0.5 >= bx[0]) & (u[..., 0] + 0.5 < bx[2])
                      & (u[..., 1] + 0.5 >= bx[1]) & (u[..., 1] + 0.5 < bx[3]))
            total_box = float(in_box.sum())
            if gx1 <= gx0 or gy1 <= gy0 or total_box == 0:
                continue
            sl = (slice(gy0 - y0, gy1 - y0), slice(gx0 - x0, gx1 - x0))
            mx, my = u[..., 0][sl], u[..., 1][sl]
            rgb = cv2.remap(tex.rgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT).astype(np.float32)
            a = cv2.remap(tex.alpha, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)[..., None]
            region = frame[gy0:gy1, gx0:gx1]
            frame[gy0:gy1, gx0:gx1] = region * (1 - a) + rgb * a
            alpha_all[gy0:gy1, gx0:gx1] = np.maximum(alpha_all[gy0:gy1, gx0:gx1], a[..., 0])
            layers.append((i, (slice(gy0, gy1), slice(gx0, gx1)), a[..., 0] > 0.5))
            fm = np.zeros((height, width), bool)
            fm[gy0:gy1, gx0:gx1] = in_box[sl]
            face_masks[i] = fm
            visible[i] = float(fm.sum()) / total_box
        occ = np.zeros((height, width), bool)
        for o in occluders:
            if o.start <= k < o.stop:
                ox0, oy0 = int(o.box[0] * width), int(o.box[1] * height)
                ox1, oy1 = int(o.box[2] * width), int(o.box[3] * height)
                frame[oy0:oy1, ox0:ox1] = np.array(o.colour, np.float32)
                occ[oy0:oy1, ox0:ox1] = True
        # Faces drawn later and occluders hide the faces under them.
        hidden = {i: occ.copy() for i in face_masks}
        for n, (i, _, _) in enumerate(layers):
            for _, sl, opaque in layers[n + 1:]:
                hidden[i][sl] |= opaque
        for i, fm in face_masks.items():
            total = fm.sum()
            seen = fm & ~hidden[i]
            visible[i] *= float(seen.sum()) / max(float(total), 1.0)
            if total == 0:
                continue
            rows, cols = np.nonzero(fm)
            boxes[i] = np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1], np.float64)
        frames[k] = np.clip(frame, 0, 255).astype(np.uint8)
        truth.masks[k] = (alpha_all > 0.5) & ~occ
        truth.boxes.append(boxes)
        truth.visible.append(visible)
    return frames, truth
