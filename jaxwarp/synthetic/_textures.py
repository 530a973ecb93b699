"""Face textures for the synthetic heads.

A texture is an RGB float32 image (h, w, 3) in [0, 255] laid out as `data/face.png`: it covers the
sphere's longitudes -80 .. +80 deg (left to right) and latitudes -75 (hair) .. +62 deg (chin, neck),
so that the face sits on the cap that faces the camera.

- "face": the packaged photo (`jaxwarp/data/face.png`, public domain; the demo's texture).
- "face:<k>": a photometric variant k of it (mirror, skin tone, gain, gamma).
- "lfw:<i>": face i (0 .. 99) of scikit-image's `lfw_subset` (25 x 25 grey crops), tinted and set
  on a head. scikit-image is a test and bench dependency, imported only when such a texture is
  asked for; nothing shipped uses it.
"""

from __future__ import annotations

import functools
from importlib import resources

import cv2
import numpy as np

from ._render import HAIR

__all__ = ["face_texture", "head_texture", "TEXTURE_SHAPE"]

TEXTURE_SHAPE = (140, 128)  # h, w of data/face.png


def _fade_to_hair(rgb: np.ndarray) -> np.ndarray:
    """Fade the corners of a face photo into hair outside an ellipse around the face."""
    h, w = rgb.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.hypot((xx + 0.5 - w / 2) / (0.42 * w), (yy + 0.5 - 0.46 * h) / (0.5 * h))
    keep = np.clip((1.08 - r) / 0.12, 0.0, 1.0)[..., None].astype(np.float32)
    return rgb * keep + HAIR * (1 - keep)


@functools.lru_cache(maxsize=1)
def face_texture() -> np.ndarray:
    """The packaged face photo, RGB float32 (h, w, 3)."""
    data = resources.files("jaxwarp").joinpath("data/face.png").read_bytes()
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise RuntimeError("jaxwarp/data/face.png could not be decoded")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB).astype(np.float32)
    return _fade_to_hair(rgb)


def _variant(rgb: np.ndarray, k: int) -> np.ndarray:
    """Photometric variant k: mirrored for odd k, a skin tone, a gain and a gamma from seed k."""
    rng = np.random.default_rng([7919, k])
    out = rgb[:, ::-1] if k % 2 else rgb
    f = np.clip(out / 255.0, 0.0, 1.0) ** rng.uniform(0.8, 1.3)
    tone = np.array([1.0, rng.uniform(0.78, 0.95), rng.uniform(0.6, 0.85)])
    f = f * rng.uniform(0.7, 1.1) * (tone / tone.max())
    return np.ascontiguousarray(np.clip(f * 255.0, 0, 255), dtype=np.float32)


def _lfw_head(index: int) -> np.ndarray:
    try:
        from skimage import data  # noqa: PLC0415 - test and bench dependency only
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("texture 'lfw:*' needs scikit-image (pip install scikit-image); the "
                          "packaged texture 'face' does not") from exc
    grey = data.lfw_subset()[index].astype(np.float32) * 255.0
    h, w = TEXTURE_SHAPE
    # The crop runs from the brows to the chin: set it where face.png has its face.
    fx0, fx1, fy0, fy1 = int(0.2 * w), int(0.8 * w), int(0.26 * h), int(0.92 * h)
    face = cv2.resize(grey, (fx1 - fx0, fy1 - fy0), interpolation=cv2.INTER_CUBIC)
    skin = np.array([1.0, 0.86, 0.74], np.float32)
    canvas = np.broadcast_to(HAIR, (h, w, 3)).astype(np.float32).copy()
    yy, xx = np.mgrid[0:h, 0:w]
    rr = np.hypot((xx + 0.5 - 0.5 * (fx0 + fx1)) / (0.55 * (fx1 - fx0)),
                  (yy + 0.5 - 0.5 * (fy0 + fy1)) / (0.55 * (fy1 - fy0)))
    alpha = np.clip((1.0 - rr) / 0.12, 0.0, 1.0)[..., None].astype(np.float32)
    patch = np.zeros_like(canvas)
    patch[fy0:fy1, fx0:fx1] = np.clip(face, 0, 255)[..., None] * skin
    return _fade_to_hair(canvas * (1 - alpha) + patch * alpha)


@functools.lru_cache(maxsize=64)
def head_texture(name: str = "face") -> np.ndarray:
    """The texture called `name` ("face", "face:<k>" or "lfw:<i>"; see the module docstring)."""
    kind, _, arg = str(name).partition(":")
    if kind == "face":
        base = face_texture()
        return base if not arg else _variant(base, int(arg))
    if kind == "lfw":
        i = int(arg)
        if not 0 <= i < 100:
            raise ValueError(f"lfw textures are lfw:0 .. lfw:99, got {name!r}")
        return _variant(_lfw_head(i), 2 * i)
    raise ValueError(f"unknown texture {name!r}: use 'face', 'face:<k>' or 'lfw:<i>'")
