"""Shared fixtures for the energy and solver tests.

The suite solves the default preset with the H0 preconditioner unless a test is marked
`multigrid` or asks for a preconditioner itself: the preconditioner changes the way to the
minimum, not the minimum (tests/test_solve_direct_reference.py and test_solve_exact_border.py
hold both to a direct solve, test_solve_normal_operator.py checks both are SPD), and the
multigrid's program takes about twice as long to compile, which on 2 cores is most of a cold
test run. Tests in subprocesses (the CLI's, batch workers) run the default as shipped.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, stack_block


@pytest.fixture(autouse=True)
def _h0_unless_multigrid(request, monkeypatch):
    if request.node.get_closest_marker("multigrid") is None:
        from jaxwarp import _config

        monkeypatch.setitem(_config._DEFAULT, "preconditioner", "h0")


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
            if np.shape(value) != old.shape:
                raise ValueError(f"{name} must have shape {old.shape}, got {np.shape(value)}")
            block = dataclasses.replace(block, **{name: jnp.asarray(value, old.dtype)})
        return block

    return make
