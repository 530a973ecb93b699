"""Shared by the tests of `jaxwarp batch`: tiny clips with a face, a broken clip, and the
arguments that keep a real batch small (a 7 x 9 mesh, x264 ultrafast, no progress bars)."""

import numpy as np

from jaxwarp.testing import FaceMotion, lfw_face, render_clip, tone_clip, vary_face

SMALL = ["--fov", "110", "--set", "rows=7", "--set", "cols=9", "--x264-preset", "ultrafast",
         "-q"]


def face_clip(path, frames: int = 8, seed: int = 0, centre=(0.25, 0.35)) -> str:
    """A 96 x 72 clip, 24 fps with a tone, of one face near a corner moving right."""
    cx, cy = centre
    mo = [FaceMotion(vary_face(lfw_face(3), seed), (cx, cy), (cx + 0.05, cy), 0.45)]
    video, _ = render_clip(72, 96, mo, frames, fov_deg=110, seed=seed)
    return tone_clip(str(path), video, width=96, height=72, fps=24)


def broken_clip(path) -> str:
    """An .mp4 that is not one: a file-type box and noise."""
    with open(path, "wb") as fh:
        fh.write(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 4)
    return str(path)


def use_compile_cache(request, monkeypatch) -> None:
    """Point the workers' persistent compile cache into pytest's cache folder (shared by the
    tests of a session, never the user's home)."""
    cache = getattr(request.config, "cache", None)
    folder = (cache.mkdir("jax") if cache is not None
              else request.getfixturevalue("tmp_path_factory").getbasetemp() / "jax")
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(folder))


def meshes(path) -> np.ndarray:
    return np.load(str(path) + ".meshes.npy")
