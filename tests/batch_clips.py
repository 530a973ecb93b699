"""Shared by the tests of `jaxwarp batch`: tiny clips with a face, a broken clip, the arguments
that keep a real batch small (a 7 x 9 mesh, x264 ultrafast, quiet), and one pool of two local
worker processes shared by every test of the session (starting workers is what costs)."""

import contextlib
import os

import numpy as np
import pytest

from jaxwarp.cli import build_parser
from jaxwarp.testing import FaceMotion, lfw_face, render_clip, tone_clip, vary_face

SMALL = ["--fov", "110", "--set", "rows=7", "--set", "cols=9", "--x264-preset", "ultrafast",
         "-q"]
CACHE_ENV = "JAXWARP_CACHE_DIR"


def face_clip(path, frames: int = 8, seed: int = 0, centre=(0.25, 0.35)) -> str:
    """A 96 x 72 clip, 24 fps with a tone, of one face (varied by `seed`) near a corner moving
    right, on one wall: the clips share their solve's shapes, so a worker compiles it once."""
    cx, cy = centre
    mo = [FaceMotion(vary_face(lfw_face(3), seed), (cx, cy), (cx + 0.05, cy), 0.45)]
    video, _ = render_clip(72, 96, mo, frames, fov_deg=110, seed=2)
    return tone_clip(str(path), video, width=96, height=72, fps=24)


def broken_clip(path) -> str:
    """An .mp4 that is not one: a file-type box and noise."""
    with open(path, "wb") as fh:
        fh.write(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 4)
    return str(path)


def cache_dir(config) -> str:
    """The workers' compilation cache: in pytest's cache folder, never the user's."""
    cache = getattr(config, "cache", None)
    if cache is not None:
        return str(cache.mkdir("jax"))
    return os.path.join(str(config.rootpath), ".pytest_cache", "jax")


@contextlib.contextmanager
def cache_env(config):
    """The compilation cache variable set while workers start (they inherit it)."""
    old = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = cache_dir(config)
    try:
        yield os.environ[CACHE_ENV]
    finally:
        if old is None:
            os.environ.pop(CACHE_ENV, None)
        else:
            os.environ[CACHE_ENV] = old


_POOLS: dict = {}


@pytest.fixture
def pool(request):
    """Two local worker processes, started once for the whole session."""
    if "local" not in _POOLS:
        from jaxwarp.batch import LocalPool

        with cache_env(request.config):
            p = LocalPool(2)
        request.config.add_cleanup(p.close)
        _POOLS["local"] = p
    return _POOLS["local"]


def batch(argv, pool=None) -> int:
    """`jaxwarp batch ARGV` (the parsed command, as `main` runs it) on `pool`."""
    from jaxwarp.batch import cmd_batch

    args = build_parser().parse_args(["batch", *argv])
    args.set = dict(args.set or {})
    return cmd_batch(args, pool=pool)


def meshes(path) -> np.ndarray:
    return np.load(str(path) + ".meshes.npy")
