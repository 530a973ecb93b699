"""The same settings give the same meshes (<= 0.01 px) on either engine and in any order: the
local engine's two workers, then the same workers taking the clips the other way round (each
now after the other clip), and Ray on a local instance with 2 CPUs (under 60 s)."""

import time

import numpy as np
import pytest

from batch_clips import SMALL, batch, cache_env, face_clip, meshes, pool  # noqa: F401
from jaxwarp.projection import uniform_grid

TOL_PX = 0.01


@pytest.fixture
def clips(tmp_path):
    d = tmp_path / "clips"
    d.mkdir()
    return face_clip(d / "a.mp4", frames=6, seed=0), \
        face_clip(d / "b.mp4", frames=6, seed=3, centre=(0.7, 0.3))


def _same(out_a, out_b):
    for name in ("a.mp4", "b.mp4"):
        ma, mb = meshes(out_a / name), meshes(out_b / name)
        assert ma.shape == mb.shape == (6, 7, 9, 2)
        assert np.abs(ma - mb).max() <= TOL_PX


def test_local_workers_in_either_order_and_ray_give_the_same_meshes(pool, clips, tmp_path,  # noqa: F811
                                                                    request):
    a, b = clips
    first, other, on_ray = tmp_path / "first", tmp_path / "other", tmp_path / "ray"
    assert batch([a, b, "--out-dir", str(first), "--save-meshes"] + SMALL, pool) == 0
    grid = uniform_grid(72, 96, 7, 9)
    for name in ("a.mp4", "b.mp4"):  # the meshes compared are corrections, not the identity
        assert np.abs(meshes(first / name) - grid).max() > 0.1
    assert batch([b, a, "--out-dir", str(other), "--save-meshes"] + SMALL, pool) == 0
    _same(first, other)

    pytest.importorskip("ray")
    t0 = time.monotonic()
    with cache_env(request.config):
        assert batch([a, b, "--out-dir", str(on_ray), "--ray", "--workers", "2",
                      "--save-meshes"] + SMALL) == 0
    assert time.monotonic() - t0 < 60
    _same(first, on_ray)
