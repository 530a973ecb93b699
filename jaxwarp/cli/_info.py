"""`jaxwarp info IN`: what jaxwarp reads from a video or a photo (size, frames, fps, rotation,
audio and the focal length it would use)."""

from __future__ import annotations

import os

from .. import video as V
from ..projection import fov_from_focal

__all__ = ["cmd_info"]


def cmd_info(args) -> int:
    if V.is_image_path(args.input) and os.path.isfile(args.input):
        img = V.read_image(args.input)
        h, w = img.shape[:2]
        got = V.exif_focal_px(args.input, w, h)
        print(f"{args.input}: photo {w}x{h}")
        if got:
            print(f"focal: {got[0]:.1f} px from {got[1]}; diagonal FOV "
                  f"{fov_from_focal(got[0], h, w):.1f} deg")
        else:
            print("focal: no EXIF focal length")
        return 0
    info = V.probe(args.input)
    dw, dh = info.display_size
    print(f"{args.input}: {info.codec} {info.width}x{info.height} (display {dw}x{dh}, rotation "
          f"{info.rotation} deg), {info.frame_count} frames, {float(info.fps):.3f} fps, "
          f"{info.duration:.3f} s")
    if info.has_audio:
        print(f"audio: {info.audio_codec} {info.audio_rate} Hz, {info.audio_channels} ch, "
              f"{info.audio_duration or 0:.3f} s")
    else:
        print("audio: none")
    f35 = V.metadata_focal_35mm(info)
    if f35:
        print(f"focal: {f35:g} mm (35 mm equivalent, from metadata)")
    return 0

