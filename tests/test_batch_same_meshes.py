"""The same settings give the same meshes (<= 0.01 px) on either engine and in any order: the
local engine with two workers, one worker taking the clips the other way round, and Ray on a
local instance with 2 CPUs (under 60 s)."""

import time

import numpy as np
import pytest

from batch_clips import SMALL, face_clip, meshes, use_compile_cache
from jaxwarp.cli import main
from jaxwarp.projection import uniform_grid

TOL_PX = 0.01


@pytest.fixture(scope="module")
def local(tmp_path_factory, request):
    """Two clips through the local engine with two workers: (input folder, output folder)."""
    with pytest.MonkeyPatch.context() as mp:
        use_compile_cache(request, mp)
        d = tmp_path_factory.mktemp("clips")
        face_clip(d / "a.mp4", frames=6, seed=0)
        face_clip(d / "b.mp4", frames=6, seed=1, centre=(0.75, 0.6))
        out = tmp_path_factory.mktemp("local")
        assert main(["batch", str(d / "a.mp4"), str(d / "b.mp4"), "--out-dir", str(out),
                     "--workers", "2", "--save-meshes"] + SMALL) == 0
    return d, out


def _same(out_a, out_b):
    for name in ("a.mp4", "b.mp4"):
        ma, mb = meshes(out_a / name), meshes(out_b / name)
        assert ma.shape == mb.shape == (6, 7, 9, 2)
        assert np.abs(ma - mb).max() <= TOL_PX


def test_the_meshes_compared_are_not_the_identity(local):
    _, out = local
    grid = uniform_grid(72, 96, 7, 9)
    assert np.abs(meshes(out / "b.mp4") - grid).max() > 1.0  # the face was corrected


def test_one_worker_in_the_other_order_gives_the_same_meshes(local, tmp_path, request,
                                                             monkeypatch):
    use_compile_cache(request, monkeypatch)
    d, out = local
    assert main(["batch", str(d / "b.mp4"), str(d / "a.mp4"), "--out-dir", str(tmp_path),
                 "--workers", "1", "--save-meshes"] + SMALL) == 0
    _same(out, tmp_path)


def test_ray_on_a_local_instance_gives_the_same_meshes(local, tmp_path, request, monkeypatch):
    pytest.importorskip("ray")
    use_compile_cache(request, monkeypatch)
    d, out = local
    t0 = time.monotonic()
    assert main(["batch", str(d), "--out-dir", str(tmp_path), "--ray", "--workers", "2",
                 "--save-meshes"] + SMALL) == 0
    assert time.monotonic() - t0 < 60
    _same(out, tmp_path)
