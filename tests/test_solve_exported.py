"""The exported solves on disk (`jaxwarp.solve._cache.Exported`): a new process loads a variant
instead of tracing it, gets the same numbers, and a change of the code or a damaged file makes a
new entry instead of a wrong answer."""

import functools
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, stack_block
from jaxwarp.solve import _cache, _core
from jaxwarp.solve._cache import Exported, export_dir

TRACES = []  # the variants traced for export


@functools.partial(jax.jit, static_argnames=("scale",))
def _affine(x, y, scale):
    return {"sum": x * scale + y, "diff": (x - y, jnp.sum(y))}


def _rebuild(leaves):
    return {"diff": (leaves[0], leaves[1]), "sum": leaves[2]}  # leaves come in sorted-key order


@pytest.fixture
def cache(monkeypatch, tmp_path):
    monkeypatch.setenv("JAXWARP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(_cache, "enable_compilation_cache", lambda: str(tmp_path / "cache"))
    TRACES.clear()
    real = jax.export.export

    def export(fn, **kw):  # the real export, counted
        def trace(*args):
            TRACES.append(args[0].shape)
            return real(fn, **kw)(*args)
        return trace

    monkeypatch.setattr(jax.export, "export", export)
    return tmp_path / "cache" / "exported"


def _args():
    return np.arange(6, dtype=np.float32).reshape(2, 3), np.ones((2, 3), np.float32)


def test_a_new_process_loads_the_variant_instead_of_tracing_it(cache):
    x, y = _args()
    first = Exported("affine", _affine, _rebuild)(x, y, scale=2.0)
    assert TRACES == [(2, 3)] and len(os.listdir(cache)) == 1
    again = Exported("affine", _affine, _rebuild)  # what the next process makes
    out = again(x, y, scale=2.0)
    assert TRACES == [(2, 3)]  # loaded from disk: not traced
    for a, b in zip(jax.tree.leaves(first), jax.tree.leaves(out)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(out["sum"], 2 * x + y)
    np.testing.assert_array_equal(out["diff"][1], 6.0)


def test_each_static_argument_and_shape_is_its_own_entry(cache):
    f = Exported("affine", _affine, _rebuild)
    x, y = _args()
    f(x, y, scale=2.0)
    f(x, y, scale=3.0)
    f(x[:1], y[:1], scale=2.0)
    f(x, y, scale=2.0)  # the first again: reused in memory
    assert TRACES == [(2, 3), (2, 3), (1, 3)] and len(os.listdir(cache)) == 3


def test_changed_code_makes_a_new_entry(cache, monkeypatch):
    x, y = _args()
    Exported("affine", _affine, _rebuild)(x, y, scale=2.0)
    env = _cache._environment()
    monkeypatch.setattr(_cache, "_environment", lambda: env + "\nan edited source file")
    Exported("affine", _affine, _rebuild)(x, y, scale=2.0)
    assert TRACES == [(2, 3), (2, 3)] and len(os.listdir(cache)) == 2


def test_a_damaged_entry_is_made_again(cache):
    x, y = _args()
    Exported("affine", _affine, _rebuild)(x, y, scale=2.0)
    (path,) = [cache / n for n in os.listdir(cache)]
    path.write_bytes(path.read_bytes()[:100])  # cut short, as by a full disk
    out = Exported("affine", _affine, _rebuild)(x, y, scale=2.0)
    np.testing.assert_array_equal(out["sum"], 2 * x + y)
    assert TRACES == [(2, 3), (2, 3)] and path.stat().st_size > 100


def test_without_a_cache_it_is_the_jitted_function(cache, monkeypatch):
    monkeypatch.setenv("JAXWARP_CACHE_DIR", "off")
    assert export_dir() is None
    x, y = _args()
    out = Exported("affine", _affine, _rebuild)(x, y, scale=5.0)
    assert isinstance(out, dict) and TRACES == [] and not cache.exists()
    np.testing.assert_array_equal(out["sum"], 5 * x + y)


def test_the_loaded_solve_gives_the_same_meshes_as_the_traced_one(cache):
    cfg = make_config("default", height=120, width=160, rows=7, cols=9)
    fd = [frame_data(cfg, 70.0, [(0, 20.0 + 4 * t, 30.0, 60.0 + 4 * t, 75.0)],
                     lines=np.array([[5.0, 100.0, 150.0, 104.0]])) for t in range(2)]
    block = stack_block(cfg, fd, [{0: 0}] * 2, 2, 2, 1)
    y0 = _core.identity_start(block)
    direct = _core._solve(block, y0, _core.held_after(block, cfg), cfg=cfg,
                          window=tuple(_core.face_window(block)))
    runs = []
    for _ in range(2):  # traced and exported, then loaded as a new process would
        solve = Exported("solve", _core._solve, lambda leaves: _core.BlockSolution(*leaves))
        runs.append(solve(block, y0, _core.held_after(block, cfg), cfg=cfg,
                          window=tuple(_core.face_window(block))))
    assert len(os.listdir(cache)) == 1 and len(TRACES) == 1
    for sol in runs:
        assert isinstance(sol, _core.BlockSolution)
        for a, b in zip(jax.tree.leaves(direct), jax.tree.leaves(sol)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
