"""`jaxwarp.video` is a package of one-concern modules; every public name is re-exported from it."""

import importlib

from jaxwarp import video as V

USED_BY_CLI_AND_TESTS = [
    "VideoError", "VideoInfo", "probe", "count_frames", "VideoReader", "VideoWriter",
    "partial_path", "upright", "to_storage", "IMAGE_EXTENSIONS", "VIDEO_EXTENSIONS",
    "is_image_path", "read_image", "write_image", "ImageSequence", "is_image_sequence",
    "read_video", "write_frames_as_video", "Frame", "exif_focal_px", "metadata_focal_35mm",
]


def test_every_name_of_the_old_module_is_there():
    missing = [n for n in USED_BY_CLI_AND_TESTS if not hasattr(V, n)]
    assert missing == [] and set(USED_BY_CLI_AND_TESTS) <= set(V.__all__)


def test_all_names_resolve_to_their_modules():
    for name in V.__all__:
        obj = getattr(V, name)
        mod = getattr(obj, "__module__", None)
        if mod is not None and callable(obj):
            assert mod.startswith("jaxwarp.video._"), (name, mod)
            assert getattr(importlib.import_module(mod), name) is obj


def test_truncation_error_is_a_video_error():
    assert issubclass(V.TruncatedVideoError, V.VideoError)
    assert issubclass(V.VideoWarning, UserWarning)
