"""Start-up: where compiled code is cached, and a pre-compile that the first solve then reuses."""

import os

import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.solve import MeshSolver, cache_dir

H, W, FOCAL = 120, 160, 70.0
CFG = make_config("default", height=H, width=W, rows=7, cols=9)


def test_the_cache_lives_under_the_users_cache_directory(monkeypatch, tmp_path):
    monkeypatch.delenv("JAXWARP_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_dir() == os.path.join(str(tmp_path), "jaxwarp", "jax")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == os.path.join(str(tmp_path / "home"), ".cache", "jaxwarp", "jax")


@pytest.mark.parametrize("value", ["off", "0", "none", "", "OFF"])
def test_the_environment_turns_it_off(monkeypatch, value):
    monkeypatch.setenv("JAXWARP_CACHE_DIR", value)
    assert cache_dir() is None


def test_the_environment_moves_it(monkeypatch, tmp_path):
    monkeypatch.setenv("JAXWARP_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert cache_dir() == str(tmp_path / "elsewhere")


@pytest.mark.parametrize("background", [False, True])
def test_precompile_is_what_the_first_solve_uses(background):
    # a configuration of its own, so that nothing compiled before in this process counts
    cfg = CFG.replace(tol_px=CFG.tol_px * (1.5 if background else 1.25))
    frames = [frame_data(cfg, FOCAL, [(0, 12.0 + 3 * t, 14.0, 42.0 + 3 * t, 50.0)])
              for t in range(4)]
    s = MeshSolver(cfg, "sequential", lookahead=2)
    th = s.precompile(frames[0], background=background)
    if th is not None:
        th.join()
    compiled = s.stats.compiles
    assert compiled >= 1 and s.stats.solves == 0  # compiled, not counted as a solve
    out = [e for fd in frames for e in s.push(fd)] + list(s.finish())
    assert [e.index for e in out] == [0, 1, 2, 3]
    assert s.stats.compiles == compiled  # the stream compiled nothing more
