"""Issue 10's quality thresholds on one small held-out scene, true inputs, full mode.

Held-out scene 1 (112 deg; a head entering from the top with its box dropped now and then, a
second one moving about inside the frame, a digital zoom out, a brick wall and 11 lines at all
angles), rendered at 320x240 over 12 frames: the default preset's 65 x 49 mesh, as at any size.
The held-out set is never tuned on (bench/tune.py sees only the training set); bench/quality.py
reports the whole set.
"""

import numpy as np
import pytest

from jaxwarp import make_config, metrics
from jaxwarp.energy import frame_data
from jaxwarp.solve import solve_meshes
from jaxwarp.synthetic import held_out


@pytest.fixture(scope="module")
def result():
    sc = held_out.scene(1, 320, 240, 12, pixels=False)
    cfg = make_config("default", height=sc.height, width=sc.width)
    fds = [frame_data(cfg, sc.focal_at(i), sc.faces[i], sc.masks[i], sc.lines[i])
           for i in range(sc.n_frames)]
    sol = solve_meshes(cfg, fds, mode="full")
    return sc, sol, metrics.evaluate(sol.meshes, sc)


def test_the_scene_is_what_it_says(result):
    sc, _, ev = result
    assert sc.visible.any(axis=0).sum() == 2 and np.ndim(sc.focal) == 1  # two heads, a zoom
    assert sc.dropped.any() and ev["details"]["line_bend"]["count"] > 20
    assert ev["details"]["beside_bend"]["count"] > 5


def test_faces_are_corrected(result):
    _, sol, ev = result
    assert sol.converged
    # issue 10's worst-scene target (the mean over the set: 0.25); the preset reaches 0.22 here
    assert ev["face_error"] <= 0.30


def test_lines_stay_straight(result):
    _, _, ev = result
    assert ev["line_bend"] <= 0.15  # far from the heads
    assert ev["beside_bend"] <= 1.0  # 1.25 to 2 head radii from a head


def test_no_wobble_and_the_border_holds(result):
    _, _, ev = result
    assert ev["wobble"] <= 0.08
    assert ev["border"] <= 1e-3  # the exact border (Config.border = "exact"): 0 by construction
