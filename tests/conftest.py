"""Shared fixtures for the energy and solver tests."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, stack_block
from jaxwarp.solve._cache import release_variants


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_variants():
    """After each test module, free the compiled solves it made: every executable holds memory
    mappings, and one process running the whole suite would pass the kernel's limit on them
    (vm.max_map_count, 65530) and crash in LLVM."""
    yield
    release_variants()


@pytest.fixture(autouse=True)
def _codec_threads_as_found():
    """A batch `Worker` made in the test process sets the process's codec threads for the
    readers and writers opened after it (`video.set_codec_threads`): each test starts from
    FFmpeg's own choice and leaves it so."""
    from jaxwarp import video

    video.set_codec_threads(None)
    yield
    video.set_codec_threads(None)


@pytest.fixture
def make_block():
    """A factory for hand-made `Block`s: every term off (zero weights, empty face slots pinned to
    the identity, no line rows, no temporal links, u = p) unless a field is given. Given fields
    are float64 numpy arrays of the field's shape, cast to the block's dtype."""

    def make(height, width, rows, cols, *, T=1, F=1, dtype=jnp.float32, **fields):
        cfg = make_config("paper", height=height, width=width, rows=rows, cols=cols)
        fd = frame_data(cfg, 1.0)
        block = stack_block(cfg, [fd] * T, [{}] * T, T, F, 1, temporal=False, dtype=dtype)
        block = dataclasses.replace(block, dstereo=jnp.zeros_like(block.dstereo))
        for name, value in fields.items():
            old = getattr(block, name)  # AttributeError for an unknown field
            if old is None:  # an optional field (the second-difference term's): its kin's shape
                old = {"alink": block.tlink, "prev2_x": block.prev_x}[name]
            if np.shape(value) != old.shape:
                raise ValueError(f"{name} must have shape {old.shape}, got {np.shape(value)}")
            block = dataclasses.replace(block, **{name: jnp.asarray(value, old.dtype)})
        return block

    return make
