"""With accel = 0 (the paper's preset; the default preset sets it) the second-difference term is absent: the block,
the residuals and the meshes of every temporal mode are what they were before it existed."""

import importlib.util
import pathlib

import numpy as np
import pytest

from jaxwarp import PRESETS, make_config
from jaxwarp.energy import frame_data, residuals, stack_block
from jaxwarp.solve import _core, identity_start

DATA = pathlib.Path(__file__).parent / "data"


def _reference_module():
    spec = importlib.util.spec_from_file_location("ref", DATA / "make_accel_off_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_off_by_default_and_absent():
    assert PRESETS["paper"].get("accel", 0.0) == 0.0
    cfg = make_config("default", height=120, width=160, rows=4, cols=5, accel=0.0, anchor=0.0)
    assert cfg.accel == 0.0
    fds = [frame_data(cfg, 70.0) for _ in range(3)]
    z = np.zeros((4, 5, 2))
    block = stack_block(cfg, fds, [{}] * 3, T=4, F=2, K=1, prev_x=z, prev2_x=z)
    assert block.alink is None and block.prev2_x is None
    after = _core.held_after(block, cfg, 3, z, None, {}, {}, x2=z, before=True)
    assert after.alink is None and after.x2 is None
    assert len(residuals(identity_start(block), block, cfg)) == 11  # the paper's terms only
    assert len(_core.held_after_residuals(identity_start(block), after, block)) == 2


@pytest.mark.parametrize("preset", ["default", "paper"])
def test_meshes_are_those_from_before_the_term(preset):
    # bit for bit when the reference was made (same machine and versions). Another jax/XLA
    # rounds the float32 iterative solve differently: up to 6e-5 px with jax 0.10.2 on the
    # stiff default weights, 5e-7 px on the paper's; the solve's own tolerance is 5e-3 px.
    ref = np.load(DATA / "accel_off_meshes.npz")
    got = _reference_module().meshes(preset)
    for key, meshes in got.items():
        np.testing.assert_allclose(meshes, ref[key], rtol=0, atol=2e-4, err_msg=key)
