"""The focal length of a photo from its EXIF tags, in pixels of the upright image."""

from __future__ import annotations

import math

from ._images import _pil

__all__ = ["exif_focal_px"]

# EXIF tags (Exif sub-IFD 0x8769)
_EXIF_IFD = 0x8769
_T_FOCAL = 0x920A            # FocalLength (mm)
_T_FOCAL35 = 0xA405          # FocalLengthIn35mmFilm (mm)
_T_FPX_RES = 0xA20E          # FocalPlaneXResolution
_T_FPY_RES = 0xA20F          # FocalPlaneYResolution
_T_FP_UNIT = 0xA210          # FocalPlaneResolutionUnit: 2 inch, 3 cm, 4 mm, 5 um
_T_EXIF_W = 0xA002           # PixelXDimension
_T_EXIF_H = 0xA003           # PixelYDimension
_UNIT_MM = {1: 25.4, 2: 25.4, 3: 10.0, 4: 1.0, 5: 1e-3}


def exif_focal_px(path: str, width: int | None = None, height: int | None = None, *,
                  sensor_width_mm: float | None = None) -> tuple[float, str] | None:
    """The focal length in pixels from a photo's EXIF, and where it came from; None if absent.

    In order: FocalLengthIn35mmFilm (converted with the frame diagonal); FocalLength with the sensor
    size (FocalPlaneX/YResolution, or `sensor_width_mm` when given). `width`/`height` are the size
    of the (upright) image the focal is for; by default the image's own.
    """
    from ..projection import focal_from_35mm

    Image, _ = _pil()
    try:
        with Image.open(path) as im:
            exif = im.getexif()
            raw_w, raw_h = im.size
            size0 = im.size
            orientation = exif.get(0x0112, 1) if exif else 1
    except Exception:
        return None
    if not exif:
        return None
    sub = {}
    try:
        sub = dict(exif.get_ifd(_EXIF_IFD))
    except Exception:
        pass
    tags = {**dict(exif), **sub}
    if orientation in (5, 6, 7, 8):
        raw_w, raw_h = raw_h, raw_w  # the upright image
    w = int(width or raw_w)
    h = int(height or raw_h)

    def num(tag):
        v = tags.get(tag)
        if v is None:
            return None
        try:
            v = float(v)
        except (TypeError, ValueError, ZeroDivisionError):
            return None
        return v if math.isfinite(v) and v > 0 else None

    f35 = num(_T_FOCAL35)
    if f35:
        return focal_from_35mm(f35, h, w), f"EXIF FocalLengthIn35mmFilm = {f35:g} mm"
    fmm = num(_T_FOCAL)
    if not fmm:
        return None
    if sensor_width_mm:
        # The sensor's long side spans the image's long side.
        return fmm * max(w, h) / float(sensor_width_mm), (
            f"EXIF FocalLength = {fmm:g} mm with a {sensor_width_mm:g} mm sensor")
    xres, yres = num(_T_FPX_RES), num(_T_FPY_RES)
    unit = int(tags.get(_T_FP_UNIT, 2) or 2)
    if xres and unit in _UNIT_MM:
        # Resolution is pixels per unit on the sensor, at the EXIF's pixel dimensions.
        exif_w = num(_T_EXIF_W) or float(size0[0])
        exif_h = num(_T_EXIF_H) or float(size0[1])
        px_per_mm = xres / _UNIT_MM[unit]
        f_px_exif = fmm * px_per_mm  # at the EXIF's own size, long-side-to-long-side
        scale = max(w, h) / max(exif_w, exif_h)
        return f_px_exif * scale, (f"EXIF FocalLength = {fmm:g} mm with focal-plane resolution "
                                   f"{xres:g}/{'in' if unit == 2 else 'unit'}")
    return None
