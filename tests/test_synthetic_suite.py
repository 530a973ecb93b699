"""The randomised scene suite: training and held-out sets, their separation, specs that render
at any size, detector-like boxes and dropped boxes."""

import ast
import os
import subprocess
import sys

import numpy as np
import pytest

from jaxwarp.synthetic import DETECTOR_BOX, detector_box, held_out, training
from jaxwarp.synthetic._suite import render_spec

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_detector_box_by_hand():
    # a 100 x 80 silhouette box at (50, 40) .. (150, 120): sw x sh of it, dy of its height lower
    sw, sh, dy = DETECTOR_BOX
    x0, y0, x1, y1 = detector_box((50.0, 40.0, 150.0, 120.0))
    np.testing.assert_allclose([x1 - x0, y1 - y0], [100 * sw, 80 * sh])
    np.testing.assert_allclose([(x0 + x1) / 2, (y0 + y1) / 2], [100.0, 80.0 + dy * 80])
    # jitter in units of the box: centre +0.1 w, width +20 %
    j = detector_box((50.0, 40.0, 150.0, 120.0), jitter=(0.1, 0.0, 0.2, 0.0))
    np.testing.assert_allclose([(j[0] + j[2]) / 2, j[2] - j[0]], [110.0, 100 * sw * 1.2])


def test_specs_are_deterministic_and_the_sets_differ():
    assert training.spec(3) == training.spec(3)
    assert training.SEED_SPACE != held_out.SEED_SPACE
    assert training.RANGES != held_out.RANGES
    assert training.spec(0) != held_out.spec(0)
    assert not set(training.RANGES.textures) & set(held_out.RANGES.textures)
    with pytest.raises(ValueError):
        training.spec(-1)


def test_ranges_hold():
    for mod in (training, held_out):
        r = mod.RANGES
        for sp in mod.specs(6):
            assert r.fov[0] <= sp.fov <= r.fov[1]
            assert 1 <= len(sp.heads) <= r.heads[1]
            for h in sp.heads:
                assert r.size[0] <= h.size <= r.size[1] and h.texture in r.textures
                assert r.speed[0] - 1e-12 <= np.hypot(*h.velocity) <= r.speed[1] + 1e-12


def test_heads_enter_and_leave_by_every_edge_and_corner():
    portals = {(h.portal, h.anchor) for sp in training.specs(40) for h in sp.heads if h.portal}
    assert {p for p, _ in portals} == {"left", "right", "top", "bottom", "top-left", "top-right",
                                       "bottom-right", "bottom-left"}
    assert {a for _, a in portals} == {"start", "end"}  # entering and leaving


def test_a_spec_renders_the_same_scene_at_any_size():
    sp = held_out.spec(2)
    small = render_spec(sp, 160, 120, 6, pixels=False)
    large = render_spec(sp, 320, 240, 6, pixels=False)
    np.testing.assert_allclose(large.head_centres, 2 * small.head_centres, rtol=1e-9)
    np.testing.assert_allclose(large.head_radius, 2 * small.head_radius, rtol=1e-9)
    np.testing.assert_array_equal(large.visible, small.visible)
    assert small.frames.shape == (6, 120, 160, 3) and not small.frames.any()  # pixels=False


def test_detector_boxes_and_dropped_boxes():
    sc = training.scene(0, 160, 120, 12, pixels=False)
    assert sc.dropped is not None and sc.dropped.shape == sc.visible.shape
    for n in range(sc.n_frames):
        ids = {f[0] for f in sc.faces[n]}
        for k in range(sc.visible.shape[1]):
            if sc.dropped[n, k]:
                assert k not in ids  # dropped on purpose, ground truth kept
        for k, x0, y0, x1, y1 in sc.faces[n]:
            # the inner face: DETECTOR_BOX[0] of the head's width where the frame does not cut it
            if 0 < x0 and x1 < sc.width:
                assert 0.9 < (x1 - x0) / (2 * DETECTOR_BOX[0] * sc.head_radius[n, k]) < 1.3


def test_lines_pass_near_the_heads():
    sc = held_out.scene(1, 320, 240, 4, pixels=False)
    d = [np.min(np.linalg.norm(p[:, None] - sc.head_centres[0][None], axis=-1) / sc.head_radius[0],
                axis=0) for p in sc.line_points[0]]
    closest = np.min(np.stack(d), axis=0)  # per head: the nearest line, in head radii
    assert np.all(closest < 2.5)


def _imports(path):
    tree = ast.parse(open(path).read())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names |= {f"{node.module}.{a.name}" for a in node.names} | {node.module or ""}
    return names


def test_tuning_never_sees_the_held_out_set():
    for name in os.listdir(os.path.join(ROOT, "bench")):
        if name.startswith("tune") and name.endswith(".py"):
            assert not any("held_out" in n for n in _imports(os.path.join(ROOT, "bench", name))), name
    code = ("import sys, bench.tune, bench.tune_eval; "
            "print('jaxwarp.synthetic.held_out' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": ROOT})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
