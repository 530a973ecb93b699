"""Subject segmentation with MediaPipe's selfie segmentation, converted to ONNX.

The network runs at its native size (256x256, or 144x256 for the landscape variant) on the whole
frame. Wide-angle frames hold faces far too small for a 256-px network, so each tracked face that
the whole-frame pass sees at low resolution is segmented again from a square crop around it,
and the crop's probability replaces the whole-frame one there (feathered at the crop's edge).
The probability is stabilised with the previous frame's, as the paper does: where the network is
confident the current frame wins, where it hesitates the previous mask carries over. It is then
resized to the frame and thresholded.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ._frames import as_rgb
from ._models import session

__all__ = ["SubjectSegmenter", "SEGMENTATION_MODELS"]

# name -> (file, network input (height, width))
SEGMENTATION_MODELS = {
    "square": ("selfie_segmentation.onnx", (256, 256)),
    "landscape": ("selfie_segmentation_landscape.onnx", (144, 256)),
}


# Crop blending weight: full in the crop's middle, fading to 0 over its outer 15 %.
_RAMP = np.clip(np.minimum(np.arange(256), 255 - np.arange(256)) / (0.15 * 256), 0, 1).astype(np.float32)
_FEATHER = np.minimum(_RAMP[:, None], _RAMP[None, :])


def _downscale(rgb: np.ndarray, w: int, h: int) -> np.ndarray:
    """Resize to (w, h), area-averaging when shrinking: first by the largest integer factor
    (OpenCV's fast path), then the rest of the way."""
    height, width = rgb.shape[:2]
    if width < w or height < h:
        return cv2.resize(rgb, (w, h), interpolation=cv2.INTER_LINEAR)
    f = min(width // w, height // h)
    if f >= 2:
        rgb = cv2.resize(rgb, (width // f, height // f), interpolation=cv2.INTER_AREA)
    if rgb.shape[:2] == (h, w):
        return rgb
    return cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)


def _run(name: str, x_uint8: np.ndarray) -> np.ndarray:
    """Run a segmentation network on an RGB uint8 image already at its input size."""
    x = x_uint8.astype(np.float32)[None] * np.float32(1.0 / 255.0)
    return session(SEGMENTATION_MODELS[name][0]).run(None, {"input_1": x})[0][0, :, :, 0]


def _affine(src_box: tuple[float, float, float, float], dst_size: tuple[int, int]) -> np.ndarray:
    """The 2x3 OpenCV matrix taking box (x0, y0, x1, y1) of one image onto a (w, h) image.

    Both sides use jaxwarp's convention (pixel j covers [j, j+1)); OpenCV's integer pixel
    centres are accounted for.
    """
    x0, y0, x1, y1 = src_box
    w, h = dst_size
    ax, ay = w / (x1 - x0), h / (y1 - y0)
    bx, by = -x0 * ax, -y0 * ay
    return np.float32([[ax, 0, 0.5 * ax + bx - 0.5], [0, ay, 0.5 * ay + by - 0.5]])


@dataclass
class SubjectSegmenter:
    """Streaming person segmentation; ``update(frame, faces=None)`` returns an (H, W) bool mask.

    ``model`` picks the whole-frame network: ``"square"``, ``"landscape"`` or ``"auto"``
    (landscape for frames at least ``landscape_aspect`` times wider than tall). ``faces`` (the
    tracker's ``(track_id, x0, y0, x1, y1)`` tuples, optional) adds a crop pass for every face the
    whole-frame pass sees at less than ``1 / crop_gain`` of the crop's resolution; the crop is
    ``crop_scale`` times the face box's longer side. At most ``max_crops`` crops run per frame,
    the faces taking turns; a face whose turn it is not reuses its last crop's probability,
    moved with its box.

    Temporal stabilisation: ``m_t = c p_t + (1 - c) m_{t-1}`` with ``c = max(min_weight,
    |2 p_t - 1|)``, on a working grid whose longer side is ``work_side``; ``min_weight=1``
    disables it. The mask is ``m_t > threshold`` after bilinear resizing to the frame.
    """

    model: str = "auto"
    threshold: float = 0.5
    min_weight: float = 0.3
    landscape_aspect: float = 1.3
    work_side: int = 512
    crop_scale: float = 3.0
    crop_gain: float = 1.5
    max_crops: int = 1
    mediapipe_resize: bool = False

    def __post_init__(self) -> None:
        if self.model not in ("auto", *SEGMENTATION_MODELS):
            raise ValueError(f"model must be 'auto', 'square' or 'landscape', got {self.model!r}")
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame."""
        self._prev: np.ndarray | None = None
        self._key: tuple | None = None
        self._crop_cache: dict[object, tuple[np.ndarray, int]] = {}  # track id -> (prob, frame run)
        self._frame = 0
        self.crops_last = 0  # crop passes run by the last update

    def model_for(self, height: int, width: int) -> str:
        """Which network the whole-frame pass uses for a frame of this size."""
        if self.model != "auto":
            return self.model
        return "landscape" if width >= self.landscape_aspect * height else "square"

    def probability(self, frame: np.ndarray) -> np.ndarray:
        """The whole-frame network's person probability at its own resolution, float32 (h, w).

        With ``mediapipe_resize`` the input is sampled as MediaPipe's ImageToTensor samples it
        (corner-aligned bilinear), which reproduces MediaPipe's own output; otherwise the frame is
        downscaled with area averaging, which aliases less on large frames.
        """
        rgb = as_rgb(frame)
        height, width = rgb.shape[:2]
        name = self.model_for(height, width)
        nh, nw = SEGMENTATION_MODELS[name][1]
        if self.mediapipe_resize:
            m = np.float32([[nw / width, 0, 0], [0, nh / height, 0]])
            x = cv2.warpAffine(rgb, m, (nw, nh), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        else:
            x = _downscale(rgb, nw, nh)
        return _run(name, x)

    def work_size(self, height: int, width: int) -> tuple[int, int]:
        """The (height, width) of the grid the probability is kept and stabilised on."""
        s = min(1.0, self.work_side / max(height, width))
        return max(1, int(round(height * s))), max(1, int(round(width * s)))

    def _crop_boxes(self, faces: Sequence, height: int, width: int) -> list[tuple[object, tuple]]:
        """(track id, square crop box in frame pixels) for faces the whole-frame pass resolves poorly."""
        nh, nw = SEGMENTATION_MODELS[self.model_for(height, width)][1]
        frame_res = min(nw / width, nh / height)
        cands = []
        for n, f in enumerate(faces):
            key = f[0] if len(f) == 5 else ("face", n)
            x0, y0, x1, y1 = (float(v) for v in f[-4:])
            side = self.crop_scale * max(x1 - x0, y1 - y0, 1.0)
            if 256.0 / side >= self.crop_gain * frame_res:
                cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
                cands.append((key, (cx - side / 2, cy - side / 2, cx + side / 2, cy + side / 2)))
        return cands

    def _paste_crop(self, rgb: np.ndarray, work: np.ndarray, box: tuple[float, float, float, float],
                    prob: np.ndarray | None = None) -> np.ndarray | None:
        """Blend a square crop's probability into ``work`` in place and return it (256x256).

        ``prob`` reuses an earlier crop's probability; without it the square network runs on the
        crop of ``rgb``.
        """
        height, width = rgb.shape[:2]
        wh, ww = work.shape
        # Integer square crop; the part outside the frame is zero, as MediaPipe pads.
        side = max(8, int(round(box[2] - box[0])))
        cx0, cy0 = int(round(box[0])), int(round(box[1]))
        box = (cx0, cy0, cx0 + side, cy0 + side)
        ix0, iy0, ix1, iy1 = max(cx0, 0), max(cy0, 0), min(cx0 + side, width), min(cy0 + side, height)
        if ix1 <= ix0 or iy1 <= iy0:
            return None
        if prob is None:
            sub = cv2.copyMakeBorder(rgb[iy0:iy1, ix0:ix1], iy0 - cy0, cy0 + side - iy1, ix0 - cx0,
                                     cx0 + side - ix1, cv2.BORDER_CONSTANT, value=(0, 0, 0))
            x = _downscale(sub, 256, 256)
            prob = _run("square", x)
        p = prob
        sx, sy = ww / width, wh / height
        wb = (box[0] * sx, box[1] * sy, box[2] * sx, box[3] * sy)
        gx0, gy0 = max(0, int(np.floor(wb[0]))), max(0, int(np.floor(wb[1])))
        gx1, gy1 = min(ww, int(np.ceil(wb[2]))), min(wh, int(np.ceil(wb[3])))
        if gx1 <= gx0 or gy1 <= gy0:
            return p
        # Map the work-grid window [gx0, gx1) x [gy0, gy1) into the crop's 256x256 grid.
        inv = _affine((wb[0] - gx0, wb[1] - gy0, wb[2] - gx0, wb[3] - gy0), (256, 256))
        size = (gx1 - gx0, gy1 - gy0)
        pc = cv2.warpAffine(p, inv, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                            borderMode=cv2.BORDER_REPLICATE)
        feather = cv2.warpAffine(_FEATHER, inv, size,
                                 flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT)
        win = work[gy0:gy1, gx0:gx1]
        work[gy0:gy1, gx0:gx1] = feather * pc + (1.0 - feather) * win
        return p

    def update_probability(self, frame: np.ndarray, faces: Sequence | None = None) -> np.ndarray:
        """The stabilised probability on the working grid (updates the state)."""
        rgb = as_rgb(frame)
        height, width = rgb.shape[:2]
        wh, ww = self.work_size(height, width)
        p = cv2.resize(self.probability(rgb), (ww, wh), interpolation=cv2.INTER_LINEAR)
        crops = self._crop_boxes(faces or (), height, width)
        # Faces take turns: the ones whose cached crop is oldest (or missing) run first.
        order = sorted(range(len(crops)), key=lambda i: self._crop_cache.get(crops[i][0], (None, -1))[1])
        fresh = set(order[: max(0, self.max_crops)])
        cache: dict[object, tuple[np.ndarray, int]] = {}
        for i, (key, box) in enumerate(crops):
            old = self._crop_cache.get(key)
            reuse = None if (i in fresh or old is None) else old[0]
            prob = self._paste_crop(rgb, p, box, reuse)
            if prob is not None:
                cache[key] = (prob, self._frame) if reuse is None else old
        self.crops_last = sum(1 for k, (_, f) in cache.items() if f == self._frame)
        self._crop_cache = cache
        self._frame += 1
        key = (height, width)
        if self._prev is None or self._key != key:
            m = p
        else:
            c = np.maximum(np.float32(self.min_weight), np.abs(2.0 * p - 1.0))
            m = c * p + (1.0 - c) * self._prev
        self._prev, self._key = m, key
        return m

    def update(self, frame: np.ndarray, faces: Sequence | None = None) -> np.ndarray:
        """The subject mask of the next frame, (H, W) bool, stabilised with the previous one."""
        rgb = as_rgb(frame)
        m = self.update_probability(rgb, faces)
        height, width = rgb.shape[:2]
        q = np.clip(m * 255.0 + 0.5, 0, 255).astype(np.uint8)
        up = q if q.shape == (height, width) else cv2.resize(q, (width, height), interpolation=cv2.INTER_LINEAR)
        return up > int(round(self.threshold * 255.0))
