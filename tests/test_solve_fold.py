"""No folded quads: a correction that would fold the mesh is relaxed or scaled toward the grid."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.projection import focal_from_fov, uniform_grid
from jaxwarp.solve import (BlockDriver, FOLD_MARGIN, MeshSolver, SlotAssigner, corner_jacobians,
                           solve_meshes, unfold)


def test_corner_jacobians_of_the_grid_and_of_a_folded_quad():
    g = uniform_grid(20, 30, 3, 4)  # 10 x 10 px cells
    np.testing.assert_allclose(corner_jacobians(g), 100.0)
    v = g.copy()
    v[1, 1] = [25.0, 15.0]  # the middle vertex pushed past its neighbours: quads fold
    assert corner_jacobians(v).min() < 0


def test_unfold_scales_by_the_exact_largest_t():
    g = uniform_grid(10, 10, 2, 2)  # one quad, 10 x 10 px
    X = np.zeros((2, 2, 2))
    X[0, 0] = [20.0, 0.0]  # corner (0, 0) moved 2 cells right: it folds at t = 1
    Xt, t = unfold(g, X)
    # the Jacobian at corner (0, 0) is (10 - 20 t) * 10: margin * 100 at t = (1 - margin) / 2
    assert t == pytest.approx((1 - FOLD_MARGIN) / 2, rel=1e-6)
    assert corner_jacobians(g + Xt).min() == pytest.approx(FOLD_MARGIN * 100, rel=1e-5)
    np.testing.assert_allclose(Xt, t * X)
    same, one = unfold(g, 0.1 * X)  # a correction that does not fold is returned as it is
    assert one == 1.0 and same is not None and np.array_equal(same, 0.1 * X)


@pytest.mark.filterwarnings("ignore:jaxwarp. the mesh solve did not reach")
def test_no_quad_folds_at_165_degrees():
    # a 400 x 400 frame at 165 degrees diagonal with a face near the corner: the solve on its
    # own folds quads; what the solver emits does not
    cfg = make_config("default", height=400, width=400, rows=17, cols=17)
    focal = focal_from_fov(165, 400, 400)
    fd = frame_data(cfg, focal, [(0, 10.0, 10.0, 110.0, 120.0), (1, 280.0, 250.0, 390.0, 390.0)])
    slots = [SlotAssigner().assign(fd.face_ids.tolist())]
    raw = BlockDriver(cfg).solve([fd], slots).X[0]
    grid = uniform_grid(400, 400, 17, 17)
    assert corner_jacobians(grid + raw).min() < 0  # the plain solve folds
    for mode in ("full", "sequential", "per_frame"):
        with pytest.warns(RuntimeWarning, match="would fold the mesh"):
            res = solve_meshes(cfg, [fd, fd], mode=mode, lookahead=1)
        for mesh in res.meshes:
            J = corner_jacobians(mesh)
            assert J.min() >= FOLD_MARGIN * 0.999 * (400 / 16) ** 2  # every quad keeps its area
        assert np.all(res.strength < 1.0) and np.all(res.strength > 0.0)
        assert np.abs(res.meshes - grid).max() > 1.0  # a correction is left
    s = MeshSolver(cfg, "sequential", lookahead=0)
    with pytest.warns(RuntimeWarning):
        e = s.push(fd)[0]
    assert 0 < e.strength < 1 and s.stats.folds == 1
