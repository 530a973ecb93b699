"""Video and image I/O: streaming decode/encode with the audio copied untouched, and metadata.

Reading yields RGB frames one at a time (`VideoReader`); writing encodes them as they come
(`VideoWriter`). Both use FFmpeg's frame and slice threads.

**Nothing lost.**

- Outputs are written into a hidden partial file beside them, `.NAME.partial-PID-HOST-TOKEN.EXT`,
  renamed onto the output only when `close()` succeeds, so an interrupted or failed run never
  leaves a file that looks complete and never half-replaces an old one. A run killed outright
  (SIGKILL; or SIGTERM where the program does not handle it) leaves its partial behind; the next
  writer of the same output removes the partials whose process is gone (`remove_stale_partials`).
- Outputs get the permissions the umask gives (mode 0666 less the umask), images and videos alike,
  also when they replace an existing file.
- An output that cannot be created fails at once with a one-line `VideoError` naming it and why.
- A stream that ends before the frame count its container declares (a cut or damaged file) raises
  `TruncatedVideoError` naming the file and both counts, unless the reader is told
  `allow_truncated=True`; then a `VideoWarning` says how many frames were kept.
- 10- and 12-bit input stays high-bit-depth where the encoder allows it (libx264, libx265):
  `VideoReader(dtype=np.uint16)` yields 16-bit RGB and `VideoWriter` encodes it at the source's
  depth. Where the depth cannot be kept, a `VideoWarning` says so once per output.

**Orientation.** Video frames are decoded in *storage* orientation; the display rotation of the
stream (its display matrix) is reported as `VideoInfo.rotation` (degrees counter-clockwise, as
FFmpeg reports it). `VideoReader(upright=True)` turns frames to display orientation and
`VideoWriter(rotation=..., upright=True)` turns them back before encoding, so the output keeps the
input's storage layout and rotation metadata while the processing sees the picture the way a
person does.

Single photos and image sequences are handled by `read_image` / `write_image` and
`ImageSequence`; `exif_focal_px` reads the focal length from a photo's EXIF.

Modules: `_probe` (metadata), `_reader`, `_writer` with `_audio` (the audio copy), `_outputs`
(partial files), `_orientation`, `_images`, `_exif` and `_sequence`.
"""

from ._common import (
    IMAGE_EXTENSIONS,
    VIDEO_EXTENSIONS,
    TruncatedVideoError,
    VideoError,
    VideoWarning,
    codec_threads,
    set_codec_threads,
)
from ._exif import exif_focal_px
from ._images import is_image_path, read_image, write_image
from ._orientation import to_storage, upright
from ._outputs import partial_path, remove_stale_partials, stale_partials
from ._probe import VideoInfo, count_frames, metadata_focal_35mm, probe
from ._reader import Frame, VideoReader, read_video
from ._sequence import ImageSequence, is_image_sequence
from ._writer import VideoWriter, pick_pix_fmt, write_frames_as_video

__all__ = [
    "set_codec_threads",
    "codec_threads",
    "VideoError",
    "TruncatedVideoError",
    "VideoWarning",
    "VideoInfo",
    "probe",
    "count_frames",
    "VideoReader",
    "VideoWriter",
    "pick_pix_fmt",
    "partial_path",
    "stale_partials",
    "remove_stale_partials",
    "upright",
    "to_storage",
    "IMAGE_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "is_image_path",
    "read_image",
    "write_image",
    "ImageSequence",
    "is_image_sequence",
    "read_video",
    "write_frames_as_video",
    "Frame",
    "exif_focal_px",
    "metadata_focal_35mm",
]
