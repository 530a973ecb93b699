"""evaluate() on a synthetic scene: identity vs the full stereographic mesh."""

import numpy as np

from jaxwarp.metrics import evaluate
from jaxwarp.projection import stereographic_mesh, uniform_grid
from jaxwarp.synthetic import make_scene

W, H, N = 160, 120, 4


def test_identity_and_stereographic_meshes():
    scene = make_scene(W, H, N, heads=2, seed=5)
    grid = uniform_grid(H, W, 25, 33)
    ident = evaluate(np.repeat(grid[None], N, axis=0), scene)
    np.testing.assert_allclose(ident["face_error"], 1.0, rtol=1e-9)
    assert ident["line_bend"] < 1e-9 and ident["wobble"] < 1e-12 and ident["border"] < 1e-12
    assert ident["details"]["line_bend"]["count"] > 5

    stereo = evaluate(np.repeat(stereographic_mesh(grid, H, W, scene.focal)[None], N, axis=0), scene)
    assert stereo["face_error"] < 0.1  # faces fixed ...
    assert stereo["line_bend"] > 1.0  # ... lines bent ...
    assert stereo["border"] > 5.0  # ... and the border pulled in
    assert stereo["wobble"] < 1e-9  # a constant mesh does not wobble
