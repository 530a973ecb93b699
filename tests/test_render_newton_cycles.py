"""Points where the renderer's Newton cycles between two cells are solved again: the table stays
within its bound on a solver mesh whose map bends sharply near the border."""

from pathlib import Path

import numpy as np

from jaxwarp.render import Renderer, invert_points, warp_points
from jaxwarp.render._map import _coefficient_table, _newton_uv

DATA = np.load(Path(__file__).parent / "data" / "render_cycle_mesh.npz")
MESH, H, W = DATA["mesh"], int(DATA["height"]), int(DATA["width"])


def test_newton_reports_the_points_it_left_moving():
    # the level-0 nodes of row y = 48, started 7 px above their answers: 3 steps leave some moving
    rows, cols = MESH.shape[:2]
    gx, gy = W / (cols - 1), H / (rows - 1)
    ox = np.arange(0.0, W + 1, 8.0)
    oy = np.full_like(ox, 48.0)
    u, v = ox / gx, (oy - 7.0) / gy
    left = []
    _newton_uv(_coefficient_table(MESH), rows, cols, u, v, ox.copy(), oy.copy(), 1e-4, 3, 0.0, left)
    assert len(left) == 1
    moving = left[0]
    miss = np.abs(warp_points(MESH, H, W, np.stack([u * gx, v * gy], -1)) - np.stack([ox, oy], -1))
    # every point not reported is where F puts it to the tolerance; each reported one is listed once
    done = np.setdiff1d(np.arange(ox.size), moving)
    assert np.all(miss[done].max(axis=-1) < 1e-2)
    assert np.unique(moving).size == moving.size


def test_table_is_within_the_bound_where_newton_cycled():
    table, _ = Renderer(H, W, tol_px=0.05).maps(MESH)
    table = table.astype(np.float64)
    o = np.stack(np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5), axis=-1)
    # the renderer's answers are where F puts them: before the fix 166 pixels missed by up to 8.8 px
    miss = np.abs(warp_points(MESH, H, W, table + 0.5) - o).max(axis=-1)
    assert miss.max() < 0.1, miss.max()
    # and within 0.05 px of Newton to 1e-6 cells, wherever that reference itself converged
    ref = invert_points(MESH, H, W, o, tol=1e-6, max_iter=50)
    ok = np.abs(warp_points(MESH, H, W, ref) - o).max(axis=-1) < 1e-4
    assert ok.mean() > 0.999
    err = np.linalg.norm(table - (ref - 0.5), axis=-1)[ok]
    assert err.max() <= 0.05, err.max()
