"""An `Exported` holds at most `MAX_READY` variants ready in memory: the oldest is let go first
and loads again from disk when met again. A long-lived process (a batch worker over clips of many
sizes) would otherwise keep every compiled executable, with its memory mappings, forever."""

import functools
import os

import jax
import numpy as np

from jaxwarp.solve import _cache
from jaxwarp.solve._cache import Exported


@functools.partial(jax.jit, static_argnames=("scale",))
def _scaled(x, scale):
    return (x * scale,)


def test_the_oldest_variant_goes_and_comes_back_from_disk(monkeypatch, tmp_path):
    monkeypatch.setenv("JAXWARP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(_cache, "enable_compilation_cache", lambda: str(tmp_path / "cache"))
    monkeypatch.setattr(_cache, "MAX_READY", 3)
    f = Exported("scaled", _scaled, tuple)
    x = np.arange(8, dtype=np.float32)
    for k in range(5):  # five shapes: only the last three stay ready
        (out,) = f(x[: k + 1], scale=2.0)
        np.testing.assert_array_equal(out, 2.0 * x[: k + 1])
    assert len(f._ready) == 3
    assert [key[2][0][0] for key in f._ready] == [(3,), (4,), (5,)]  # the newest shapes
    assert len(os.listdir(tmp_path / "cache" / "exported")) == 5  # every one kept on disk
    made = _cache.variants()
    (out,) = f(x[:1], scale=2.0)  # the first shape again: loaded, still right
    np.testing.assert_array_equal(out, 2.0 * x[:1])
    assert _cache.variants() == made + 1 and len(f._ready) == 3
