"""Face detection with CenterFace (ONNX, shipped in ``jaxwarp/models``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ._frames import as_rgb
from ._models import session

__all__ = ["FaceDetector", "nms", "box_iou"]

_STRIDE = 4  # CenterFace's heatmap stride
_ALIGN = 32  # CenterFace's input sizes must be multiples of 32


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU of boxes a (N, 4) and b (M, 4) in x0, y0, x1, y1 form, as (N, M)."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    ix0 = np.maximum(a[:, None, 0], b[None, :, 0])
    iy0 = np.maximum(a[:, None, 1], b[None, :, 1])
    ix1 = np.minimum(a[:, None, 2], b[None, :, 2])
    iy1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(ix1 - ix0, 0, None) * np.clip(iy1 - iy0, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Indices of the boxes kept by greedy non-maximum suppression, best score first."""
    order = np.argsort(-np.asarray(scores), kind="stable")
    keep: list[int] = []
    iou = box_iou(boxes, boxes)
    suppressed = np.zeros(len(order), bool)
    for i in order:
        if suppressed[i]:
            continue
        keep.append(int(i))
        suppressed |= iou[i] >= iou_threshold
    return np.asarray(keep, np.int64)


@dataclass
class FaceDetector:
    """CenterFace on one RGB frame, at a resolution chosen to find faces of ``min_face`` px.

    The frame is scaled by ``s = min(net_face / min_face, max_scale)`` so that a face
    ``min_face`` pixels across covers about ``net_face`` pixels at the network input (CenterFace
    finds faces down to roughly 12-16 px, reliably from about 20 px), and the scaled image is
    padded to a multiple of 32. ``max_scale`` > 1 lets a small frame be enlarged for its
    smallest faces. ``max_side`` bounds the longer side of the network input (a larger frame is
    scaled further, so its smallest reliable face grows above ``min_face``).

    ``detect`` returns (N, 5) float32 rows x0, y0, x1, y1, score in frame pixels, clipped to
    the frame, scores >= ``threshold``, after non-maximum suppression.
    """

    threshold: float = 0.5
    min_face: float = 30.0
    net_face: float = 20.0
    max_side: int = 1280
    max_scale: float = 1.0
    nms_iou: float = 0.3
    model: str = "centerface.onnx"

    def input_scale(self, height: int, width: int) -> float:
        """The factor from frame pixels to network-input pixels."""
        s = min(self.max_scale, self.net_face / max(self.min_face, 1e-6))
        return min(s, self.max_side / max(height, width))

    def input_size(self, height: int, width: int) -> tuple[int, int]:
        """Network input (height, width): the scaled frame rounded up to multiples of 32."""
        s = self.input_scale(height, width)
        h = max(_ALIGN, int(math.ceil(height * s / _ALIGN)) * _ALIGN)
        w = max(_ALIGN, int(math.ceil(width * s / _ALIGN)) * _ALIGN)
        return h, w

    def detect(self, frame: np.ndarray) -> np.ndarray:
        """Detect faces in an RGB uint8 frame; (N, 5) rows x0, y0, x1, y1, score."""
        rgb = as_rgb(frame)
        height, width = rgb.shape[:2]
        s = self.input_scale(height, width)
        nh, nw = self.input_size(height, width)
        sw, sh = max(1, int(round(width * s))), max(1, int(round(height * s)))
        small = rgb if (sw, sh) == (width, height) else cv2.resize(rgb, (sw, sh), interpolation=cv2.INTER_AREA)
        blob = np.zeros((1, 3, nh, nw), np.float32)
        blob[0, :, :sh, :sw] = small.transpose(2, 0, 1)
        heat, scale, offset, _ = session(self.model).run(None, {"input.1": blob})
        dets = self._decode(heat[0, 0], scale[0], offset[0], sh, sw)
        if len(dets) == 0:
            return np.zeros((0, 5), np.float32)
        dets[:, 0:4:2] *= width / sw
        dets[:, 1:4:2] *= height / sh
        dets[:, 0:4:2] = np.clip(dets[:, 0:4:2], 0, width)
        dets[:, 1:4:2] = np.clip(dets[:, 1:4:2], 0, height)
        ok = (dets[:, 2] - dets[:, 0] > 1) & (dets[:, 3] - dets[:, 1] > 1)
        return dets[ok].astype(np.float32)

    def _decode(self, heat: np.ndarray, scale: np.ndarray, offset: np.ndarray, sh: int, sw: int) -> np.ndarray:
        """Heatmap peaks above threshold -> boxes in network-input pixels, after NMS."""
        peaks = heat >= self.threshold
        if not peaks.any():
            return np.zeros((0, 5), np.float32)
        local_max = heat >= cv2.dilate(heat, np.ones((3, 3), np.uint8))
        ys, xs = np.nonzero(peaks & local_max)
        score = heat[ys, xs]
        bh = np.exp(scale[0, ys, xs]) * _STRIDE
        bw = np.exp(scale[1, ys, xs]) * _STRIDE
        cy = (ys + offset[0, ys, xs] + 0.5) * _STRIDE
        cx = (xs + offset[1, ys, xs] + 0.5) * _STRIDE
        boxes = np.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2, score], axis=1).astype(np.float64)
        # Peaks in the zero padding are not faces of this frame.
        inside = (cx < sw) & (cy < sh)
        boxes = boxes[inside]
        if len(boxes) == 0:
            return np.zeros((0, 5), np.float32)
        keep = nms(boxes[:, :4], boxes[:, 4], self.nms_iou)
        return boxes[keep]
