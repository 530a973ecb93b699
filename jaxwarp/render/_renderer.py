"""Rendering at mesh cost: the inverse map on nested node grids, with a bound on its error.

The inverse G = F^-1 is solved by Newton at output nodes `step` px apart and interpolated to every
pixel by one `cv2.resize`. The nodes sit at (k s, l s) in continuous coordinates; `cv2.resize`
puts node k at big-image position (k + 1/2) s, so the frame is the crop of the resized image from
s/2: its pixel j samples node coordinate (j + 1/2) / s, which is exactly pixel centre j + 1/2.

With a tolerance the error is bounded (`_bound`): node cells whose bound exceeds it are split in
two along each axis, down to the finest step (their new nodes solved by Newton from the coarser
interpolant; the others interpolated, which is the same bilinear function), and the pixels of
finest cells still over the bound are solved exactly. The remap tables hold G - 1/2 (OpenCV's
pixel-centre convention), float32 or on request fixed point (`cv2.convertMaps`, 1/32 px).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import cv2
import numpy as np

from ._bound import cell_tables, grid_corners, newton_constants, node_cell_bound
from ._map import _check_mesh, _check_size, _coefficient_table, _newton_uv, invert_points, warp_points

__all__ = ["Renderer", "RenderStats", "inverse_maps", "remap_frame", "render_frame"]

#: CV_16SC2 tables round each coordinate to 1/32 px: at most sqrt(2)/64 px.
QUANTISATION_PX = math.sqrt(2.0) / 64.0
#: Newton's tolerance at nodes and pixels plus float32 rounding of the table values.
_SLACK_PX = 2e-3
_NEWTON_TOL_PX = 1e-3
_FAST_NEWTON_TOL_PX = 1e-2


class RenderStats(NamedTuple):
    """What the last `Renderer` call did.

    nodes: Newton solves at nodes, all levels; refined_pixels: pixels solved exactly;
    node_iterations / pixel_iterations: Newton iterations of those solves (their largest count);
    levels: node-grid levels used; bound_px: the bound on |table - exact inverse| at every pixel
    centre, fixed-point rounding included (inf without a tolerance).
    """

    nodes: int
    refined_pixels: int
    node_iterations: int
    pixel_iterations: int
    levels: int
    bound_px: float


class _Plan(NamedTuple):
    """Geometry shared by every frame of one size, mesh shape and step: read-only arrays."""

    height: int
    width: int
    rows: int
    cols: int
    steps: tuple  # node spacing per level, coarse to fine
    nx0: int  # node cells per row at level 0
    ny0: int
    gx: float
    gy: float


@functools.lru_cache(maxsize=32)
def _plan(height: int, width: int, rows: int, cols: int, step: int, coarse: int) -> _Plan:
    steps = []
    s = coarse
    while s >= step:
        steps.append(s)
        s //= 2
    return _Plan(height, width, rows, cols, tuple(steps), -(-width // coarse), -(-height // coarse),
                 width / (cols - 1), height / (rows - 1))


def _check_step(step, name: str) -> int:
    if int(step) != step or step < 2 or int(step) % 2:
        raise ValueError(f"{name} must be an even integer >= 2 px, got {step!r}")
    return int(step)


def _default_steps(height: int, width: int, rows: int, cols: int, bounded: bool) -> tuple[int, int]:
    """(finest, coarsest) node spacing. Bounded: 4 px, coarsest the largest 4 * 2^k <= min(16, cell).
    Unbounded: one level at half the smaller cell side rounded down to even, 4 to 8 px."""
    cell = min(width / (cols - 1), height / (rows - 1))
    if not bounded:
        s = int(np.clip(2 * math.floor(cell / 4), 4, 8))
        return s, s
    coarse = 4
    while coarse * 2 <= min(16.0, cell):
        coarse *= 2
    return 4, coarse


def _upsample(g: np.ndarray) -> np.ndarray:
    """A node grid (n+1, m+1) at half the spacing, (2n+1, 2m+1), by bilinear interpolation."""
    n, m = g.shape[0] - 1, g.shape[1] - 1
    out = np.empty((2 * n + 1, 2 * m + 1), dtype=g.dtype)
    out[::2, ::2] = g
    out[1::2, ::2] = 0.5 * (g[:-1] + g[1:])
    out[::2, 1::2] = 0.5 * (g[:, :-1] + g[:, 1:])
    out[1::2, 1::2] = 0.5 * (out[1::2, :-1:2] + out[1::2, 2::2])
    return out


class Renderer:
    """Warps frames of one size by meshes, keeping its buffers and the last inverse between calls.

    `Renderer(height, width)(frame, mesh)` gives out(o) = frame(F^-1(o)), bilinear, border
    replicated. With `tol_px` (default 0.05) the remap table is within `tol_px` of the exact inverse
    at every pixel centre, fixed-point rounding included (`stats.bound_px` is the bound reached);
    `tol_px=None` interpolates the node inverse without a bound, fastest. `fixed_point=True` gives
    CV_16SC2 tables (rounded to 1/32 px, which takes 0.022 px of the tolerance; with OpenCV 5 their
    remap plus `cv2.convertMaps` costs what a float-table remap does). `step` is the finest node
    spacing and `coarse_step` the first level's (even integers, px; coarse_step = step * 2^k).
    Keep one Renderer per video and thread: each call starts Newton from the last call's nodes and
    refined pixels, and reuses its buffers.
    """

    def __init__(
        self,
        height: int,
        width: int,
        *,
        tol_px: float | None = 0.05,
        fixed_point: bool = False,
        step: int | None = None,
        coarse_step: int | None = None,
    ):
        self.height, self.width = _check_size(height, width)
        if tol_px is not None and not (math.isfinite(tol_px) and tol_px > 0):
            raise ValueError(f"tol_px must be a positive finite number or None, got {tol_px!r}")
        self.tol_px = None if tol_px is None else float(tol_px)
        self.fixed_point = bool(fixed_point)
        if self.tol_px is not None:
            budget = self.tol_px - _SLACK_PX - (QUANTISATION_PX if self.fixed_point else 0.0)
            if budget <= 0:
                raise ValueError(
                    f"tol_px={tol_px!r} is below the fixed-point rounding "
                    f"({QUANTISATION_PX + _SLACK_PX:.3f} px): raise it or pass fixed_point=False"
                )
        self.step = None if step is None else _check_step(step, "step")
        self.coarse_step = None if coarse_step is None else _check_step(coarse_step, "coarse_step")
        if self.step is not None and self.coarse_step is not None:
            ratio = self.coarse_step // self.step
            if self.coarse_step % self.step or ratio & (ratio - 1):
                raise ValueError(f"coarse_step must be step * 2^k, got {coarse_step!r} and {step!r}")
        self._plan_prev: _Plan | None = None  # the last call's plan, and per level its node grids
        self._exact_prev: list = []  # (u, v) per level with every node solved so far exact
        self._big_prev: np.ndarray | None = None  # the last call's big table (refined pixels exact)
        self._buffers: dict = {}
        self.stats: RenderStats | None = None

    # -- the inverse ------------------------------------------------------------------------
    def _plan_for(self, rows: int, cols: int) -> _Plan:
        bounded = self.tol_px is not None
        fine, coarse = _default_steps(self.height, self.width, rows, cols, bounded)
        if self.coarse_step is not None:
            coarse = self.coarse_step
            if self.step is None:  # the finest power-of-2 division of coarse_step, >= `fine`
                f = coarse
                while f % 4 == 0 and f // 2 >= fine:
                    f //= 2
                fine = f
        if self.step is not None:
            fine = self.step
            if self.coarse_step is None:  # the largest step * 2^k up to the default coarse step
                c = fine
                while c * 2 <= coarse:
                    c *= 2
                coarse = c
        if not bounded:
            coarse = fine
        return _plan(self.height, self.width, rows, cols, fine, coarse)

    def _budget(self) -> float:
        return self.tol_px - _SLACK_PX - (QUANTISATION_PX if self.fixed_point else 0.0)

    def _warm(self, plan: _Plan, level: int):
        """The last call's node grids (u, v) at `level` if it had the same plan, else None."""
        if self._plan_prev == plan and level < len(self._exact_prev):
            return self._exact_prev[level]
        return None

    def _solve_level0(self, plan: _Plan, m: np.ndarray, coef, tol: float, settle: float):
        s = plan.steps[0]
        xs = np.arange(plan.nx0 + 1, dtype=np.float32) * s
        ys = np.arange(plan.ny0 + 1, dtype=np.float32) * s
        ox, oy = np.meshgrid(xs, ys)
        warm = self._warm(plan, 0)
        if warm is not None:
            u, v = warm[0].astype(np.float32), warm[1].astype(np.float32)
        else:
            u, v = (g.astype(np.float32) for g in _cold_start(m, plan, ox, oy, coef, tol))
        uf, vf = u.reshape(-1), v.reshape(-1)
        left: list = []
        it = _newton_uv(coef, plan.rows, plan.cols, uf, vf, ox.reshape(-1), oy.reshape(-1), tol, 30,
                        settle, left)
        _rescue(m, plan, uf, vf, ox.reshape(-1), oy.reshape(-1), left, tol)
        return u.astype(np.float64), v.astype(np.float64), it

    def _tables(self, mesh) -> tuple[_Plan, np.ndarray, np.ndarray]:
        """The node grid of the finest level reached (u, v in grid units), refined pixels applied
        to the big float32 table, which is returned (its crop from s/2 is the frame's table)."""
        m = _check_mesh(mesh)
        rows, cols = m.shape[:2]
        plan = self._plan_for(rows, cols)
        coef = _coefficient_table(m, np.float32)
        gmin, gmax = min(plan.gx, plan.gy), max(plan.gx, plan.gy)
        bounded = self.tol_px is not None
        # Unbounded, the interpolant errs by 0.05 - 2 px: 0.01 px at the nodes is plenty.
        tol = (_NEWTON_TOL_PX if bounded else _FAST_NEWTON_TOL_PX) / gmax  # grid units
        tables = cell_tables(m, plan.height, plan.width) if bounded else None
        settle = _settle(tables.newton if bounded else newton_constants(m, plan.gx, plan.gy),
                         tol, gmin)

        u, v, it0 = self._solve_level0(plan, m, coef, tol, settle)
        exact = [(u, v)]
        n_nodes, node_it, pix, pix_it, accepted, level = u.size, it0, 0, 0, 0.0, 0
        if bounded:
            budget = self._budget()
            s0 = plan.steps[0]
            origin = np.meshgrid(np.arange(plan.nx0) * s0, np.arange(plan.ny0) * s0)
            b = node_cell_bound(tables, grid_corners(u), grid_corners(v), s0, origin, budget)
            flag = b > budget
            accepted = float(np.max(b[~flag], initial=0.0))
            delta = np.zeros(u.shape)
            while flag.any() and level + 1 < len(plan.steps):
                level += 1
                u, v, delta, flag, ex, n_new, it, acc = _refine_level(
                    plan, level, u, v, delta, flag, tables, m, coef, tol, settle, budget,
                    self._warm(plan, level),
                )
                exact.append(ex)
                n_nodes += n_new
                node_it = max(node_it, it)
                accepted = max(accepted, acc)
        s = plan.steps[level]
        prev = self._big_prev if self._plan_prev == plan else None
        big = self._resize(u, v, plan, s, avoid=prev)
        if bounded and flag.any():
            if prev is not None and prev.shape != big.shape:
                prev = None
            pix, pix_it = _refine_pixels(plan, s, u, v, flag, m, coef, tol, settle, big, prev)
        # Keep every level's grids: a coarser level reached now keeps the finer ones of before.
        if self._plan_prev == plan:
            exact += self._exact_prev[len(exact):]
        self._plan_prev, self._exact_prev, self._big_prev = plan, exact, big
        bound = accepted + _SLACK_PX + (QUANTISATION_PX if self.fixed_point else 0.0)
        self.stats = RenderStats(n_nodes, pix, node_it, pix_it, level + 1,
                                 bound if bounded else math.inf)
        return plan, big, s

    def _resize(self, u, v, plan: _Plan, s: int, avoid: np.ndarray | None) -> np.ndarray:
        """The node grids resized to the big float32 table (pixel units minus 1/2), written into
        one of two buffers of that shape, not `avoid` (the last call's table, a start for Newton)."""
        ny, nx = u.shape[0] - 1, u.shape[1] - 1
        node_map = np.empty((ny + 1, nx + 1, 2), dtype=np.float32)
        node_map[..., 0] = u * plan.gx - 0.5
        node_map[..., 1] = v * plan.gy - 0.5
        shape = ((ny + 1) * s, (nx + 1) * s, 2)
        pair = self._buffers.get(("big", shape))
        if pair is None:
            pair = self._buffers[("big", shape)] = [np.empty(shape, np.float32), None]
        big = pair[0] if pair[0] is not avoid else pair[1]
        if big is None:
            big = pair[1] = np.empty(shape, np.float32)
        cv2.resize(node_map, (shape[1], shape[0]), dst=big, interpolation=cv2.INTER_LINEAR)
        return big

    def inverse(self, mesh: np.ndarray) -> np.ndarray:
        """The float32 table (H, W, 2) of source positions minus 1/2 for every output pixel centre,
        a view into the renderer's buffer (valid until the next call)."""
        plan, big, s = self._tables(mesh)
        h = s // 2
        return big[h : h + plan.height, h : h + plan.width]

    def maps(self, mesh: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(map1, map2) for `cv2.remap`: CV_16SC2 + CV_16UC1 fixed point, or the float32 (H, W, 2)
        table and None. Buffers of the renderer, valid until the next call."""
        table = self.inverse(mesh)
        if not self.fixed_point:
            return table, None
        key = ("fixed", self.height, self.width)
        if key not in self._buffers:
            self._buffers[key] = (np.empty((self.height, self.width, 2), np.int16),
                                  np.empty((self.height, self.width), np.uint16))
        m1, m2 = self._buffers[key]
        cv2.convertMaps(table, None, cv2.CV_16SC2, dstmap1=m1, dstmap2=m2)
        return m1, m2

    def render(self, frame: np.ndarray, mesh: np.ndarray, *, out: np.ndarray | None = None):
        """out(o) = frame(F^-1(o)), bilinear, border replicated; same size and dtype as `frame`."""
        img = np.asarray(frame)
        if img.ndim not in (2, 3) or img.shape[:2] != (self.height, self.width):
            raise ValueError(
                f"frame must be ({self.height}, {self.width}) or ({self.height}, {self.width}, C) "
                f"for this Renderer, got shape {img.shape}"
            )
        map1, map2 = self.maps(mesh)
        return cv2.remap(img, map1, map2, cv2.INTER_LINEAR, dst=out,
                         borderMode=cv2.BORDER_REPLICATE)

    __call__ = render


def _settle(newton: np.ndarray, tol: float, gmin: float) -> np.ndarray:
    """Per cell, the step (grid units) below which a Newton point that stays in the cell is within
    `tol`: error <= newton / (2 gmin) (1.1 d)^2 (`newton_constants`; 1.1 covers error vs step).
    float32, inf for affine cells, 0 on folds."""
    with np.errstate(divide="ignore"):
        return np.sqrt(tol * gmin / (0.61 * newton)).astype(np.float32)


def _cold_start(m, plan: _Plan, ox, oy, coef, tol):
    """Level-0 start without a previous call: Newton on every 4th node from s = 2 o - F(o),
    whose displacement s - o is interpolated to all nodes."""
    ny, nx = ox.shape[0] - 1, ox.shape[1] - 1
    iy = np.unique(np.r_[np.arange(0, ny + 1, 4), ny])
    ix = np.unique(np.r_[np.arange(0, nx + 1, 4), nx])
    o = np.stack([ox[np.ix_(iy, ix)], oy[np.ix_(iy, ix)]], axis=-1)
    s0 = 2.0 * o - warp_points(m, plan.height, plan.width, o)
    u = s0[..., 0].reshape(-1) / plan.gx
    v = s0[..., 1].reshape(-1) / plan.gy
    _newton_uv(coef, plan.rows, plan.cols, u, v, o[..., 0].reshape(-1).copy(),
               o[..., 1].reshape(-1).copy(), 10 * tol, 30)
    du = u.reshape(o.shape[:2]) - o[..., 0] / plan.gx
    dv = v.reshape(o.shape[:2]) - o[..., 1] / plan.gy
    # Interpolate the displacement separably to every node (np.interp along each axis).
    fy = np.interp(np.arange(ny + 1), iy, np.arange(iy.size))
    fx = np.interp(np.arange(nx + 1), ix, np.arange(ix.size))
    mapx, mapy = np.meshgrid(fx.astype(np.float32), fy.astype(np.float32))
    d = cv2.remap(np.stack([du, dv], -1).astype(np.float32), mapx, mapy, cv2.INTER_LINEAR,
                  borderMode=cv2.BORDER_REPLICATE)
    return ox / plan.gx + d[..., 0], oy / plan.gy + d[..., 1]


def _hanging(flag: np.ndarray, shape: tuple) -> np.ndarray:
    """New nodes (shape = the finer grid) on an edge between a flagged and an unflagged cell of
    the coarser level: they keep the coarse interpolant so that the unflagged cell's is unchanged
    (hanging nodes). Edges on the grid's border have one cell and are not hanging."""
    hang = np.zeros(shape, dtype=bool)
    # Vertical edges: node (2a+1, 2b) between cells (a, b-1) and (a, b).
    hang[1::2, 2:-2:2] = flag[:, :-1] != flag[:, 1:]
    # Horizontal edges: node (2a, 2b+1) between cells (a-1, b) and (a, b).
    hang[2:-2:2, 1::2] = flag[:-1, :] != flag[1:, :]
    return hang


def _rescue(m, plan: _Plan, u, v, ox, oy, left: list, tol: float) -> None:
    """The points `_newton_uv` left still moving (`left`): Newton can cycle between two cells
    across a strong kink of F, and the error bounds assume solved points are exact. Each is solved
    again in float64 from s = 2 o - F(o) (`invert_points`) and keeps whichever answer F maps
    closer to its target o (pixels). u, v (grid units) are updated in place."""
    if not left or left[0].size == 0:
        return
    idx = left[0]
    o = np.stack([ox[idx], oy[idx]], axis=-1).astype(np.float64)
    now = np.stack([u[idx] * plan.gx, v[idx] * plan.gy], axis=-1).astype(np.float64)
    new = invert_points(m, plan.height, plan.width, o, tol=tol, max_iter=60)
    miss_now = np.abs(warp_points(m, plan.height, plan.width, now) - o).max(axis=-1)
    miss_new = np.abs(warp_points(m, plan.height, plan.width, new) - o).max(axis=-1)
    better = miss_new < miss_now
    u[idx[better]] = new[better, 0] / plan.gx
    v[idx[better]] = new[better, 1] / plan.gy


def _refine_level(plan, level, u, v, delta, flag, tables, m, coef, tol, settle, budget, warm):
    """Level `level` from the one above: the node grids halved; new nodes of flagged cells solved
    by Newton and the others interpolated (the same bilinear function); bounds of the flagged
    cells' children. Hanging nodes (`_hanging`) keep the interpolant and their error, `delta` (px),
    enters the bounds of the cells they are corners of. `warm`: the last call's grids at this level
    (Newton's start), or None. Returns the new grids, delta and flags, the grids with every solved
    node exact, the nodes solved, Newton's iterations and the largest bound accepted."""
    s = plan.steps[level]
    uf, vf = _upsample(u), _upsample(v)
    df = np.zeros(uf.shape)
    df[::2, ::2] = delta
    child = np.repeat(np.repeat(flag, 2, axis=0), 2, axis=1)
    need = np.zeros(uf.shape, dtype=bool)
    need[:-1, :-1] |= child
    need[:-1, 1:] |= child
    need[1:, :-1] |= child
    need[1:, 1:] |= child
    need[::2, ::2] = False  # nodes of the level above are solved already
    idx = np.flatnonzero(need)
    iy, ix = np.divmod(idx, uf.shape[1])
    u_start, v_start = uf.reshape(-1)[idx], vf.reshape(-1)[idx]
    src = (uf, vf) if warm is None or warm[0].shape != uf.shape else warm
    uu = src[0].reshape(-1)[idx].astype(np.float32)
    vv = src[1].reshape(-1)[idx].astype(np.float32)
    ox, oy = (ix * s).astype(np.float32), (iy * s).astype(np.float32)
    left: list = []
    it = _newton_uv(coef, plan.rows, plan.cols, uu, vv, ox, oy, tol, 30, settle, left)
    _rescue(m, plan, uu, vv, ox, oy, left, tol)
    hang = _hanging(flag, uf.shape).reshape(-1)[idx]
    exact_u, exact_v = uf.copy(), vf.copy()  # every solved node exact: for the bounds' cell ranges
    exact_u.reshape(-1)[idx] = uu
    exact_v.reshape(-1)[idx] = vv
    solved = idx[~hang]
    uf.reshape(-1)[solved] = uu[~hang]
    vf.reshape(-1)[solved] = vv[~hang]
    df.reshape(-1)[idx[hang]] = np.hypot((uu - u_start)[hang] * plan.gx,
                                         (vv - v_start)[hang] * plan.gy)
    cells = np.flatnonzero(child)
    cy, cx = np.divmod(cells, child.shape[1])

    def corners(g):
        return g[cy, cx], g[cy, cx + 1], g[cy + 1, cx], g[cy + 1, cx + 1]

    b = node_cell_bound(tables, corners(exact_u), corners(exact_v), s, (cx * s, cy * s), budget)
    d00, d01, d10, d11 = corners(df)
    b = b + np.maximum(np.maximum(d00, d01), np.maximum(d10, d11))
    over = b > budget
    new_flag = np.zeros(child.shape, dtype=bool)
    new_flag.reshape(-1)[cells[over]] = True
    return (uf, vf, df, new_flag, (exact_u, exact_v), idx.size, it,
            float(np.max(b[~over], initial=0.0)))


def _refine_pixels(plan, s, u, v, flag, m, coef, tol, settle, big, prev) -> tuple[int, int]:
    """Exact inverse at the pixels of flagged finest cells, by Newton from the last call's table
    `prev` (None: from the bilinear interpolant), written into the big table (offset s/2).
    Returns the pixels solved and Newton's iterations."""
    cy, cx = np.nonzero(flag)
    h, wb = s // 2, big.shape[1]
    t = np.arange(s)
    # Flat positions in the big table: block origin + offset of each of its s x s pixels.
    pos = ((cy * s + h) * wb + (cx * s + h))[:, None] + (t[:, None] * wb + t[None, :]).reshape(1, -1)
    ox = (cx * s).astype(np.float32)[:, None] + np.tile(t + 0.5, s).astype(np.float32)[None, :]
    oy = (cy * s).astype(np.float32)[:, None] + np.repeat(t + 0.5, s).astype(np.float32)[None, :]
    pos, ox, oy = pos.reshape(-1), ox.reshape(-1), oy.reshape(-1)
    if plan.width % s or plan.height % s:  # blocks over the right or bottom edge
        inside = (ox < plan.width) & (oy < plan.height)
        pos, ox, oy = pos[inside], ox[inside], oy[inside]
    # The (x, y) float32 pairs seen as complex64: one 1-D gather and scatter per pixel.
    flat = big.reshape(-1).view(np.complex64)
    start = np.take((prev.reshape(-1).view(np.complex64) if prev is not None else flat), pos)
    uu = (start.real + np.float32(0.5)) * np.float32(1.0 / plan.gx)
    vv = (start.imag + np.float32(0.5)) * np.float32(1.0 / plan.gy)
    left: list = []
    it = _newton_uv(coef, plan.rows, plan.cols, uu, vv, ox, oy, tol, 30, settle, left)
    _rescue(m, plan, uu, vv, ox, oy, left, tol)
    out = np.empty(pos.size, np.complex64)
    out.real = uu * np.float32(plan.gx) - np.float32(0.5)
    out.imag = vv * np.float32(plan.gy) - np.float32(0.5)
    flat[pos] = out
    return int(pos.size), it


def inverse_maps(
    mesh: np.ndarray,
    height: int,
    width: int,
    *,
    step: int | None = None,
    tol_px: float | None = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """Remap tables (map_x, map_y), float32 (H, W): the source of every output pixel, for cv2.remap.

    For output pixel (i, j), centre o = (j + 0.5, i + 0.5), the tables hold s - 0.5 with
    s = F^-1(o) (OpenCV's pixel-centre convention), within `tol_px` of the exact inverse at every
    pixel centre (`Renderer`, float tables); `tol_px=None`: interpolated nodes `step` px apart,
    unbounded (up to ~1 px next to sharp mesh kinks). `step`: the finest node spacing, even, px.
    """
    r = Renderer(height, width, tol_px=tol_px, fixed_point=False, step=step)
    table = r.inverse(mesh)
    return np.ascontiguousarray(table[..., 0]), np.ascontiguousarray(table[..., 1])


def remap_frame(frame: np.ndarray, map_x: np.ndarray, map_y: np.ndarray | None) -> np.ndarray:
    """cv2.remap, bilinear, border replicated (samples a hair outside the frame take the edge).

    map_x, map_y: float32 tables (`inverse_maps`), or `Renderer.maps`' pair."""
    return cv2.remap(frame, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def render_frame(
    frame: np.ndarray,
    mesh: np.ndarray,
    *,
    step: int | None = None,
    tol_px: float | None = 0.05,
) -> np.ndarray:
    """Warp a frame (H, W, C) by a mesh: out(o) = frame(F^-1(o)), bilinear, border replicated.

    The output has the input's size: nothing is cropped and, with border replication, a mesh whose
    border stays on the frame border leaves no black edges. The table is within `tol_px` of the
    exact inverse, fixed-point rounding included (`Renderer`); for a video keep one `Renderer`,
    which reuses its buffers and starts from the last frame's inverse.
    """
    img = np.asarray(frame)
    if img.ndim not in (2, 3):
        raise ValueError(f"frame must be (H, W) or (H, W, C), got shape {img.shape}")
    height, width = img.shape[:2]
    return Renderer(height, width, tol_px=tol_px, step=step).render(img, mesh)
