"""Rendering cost and accuracy: the previous path against `Renderer`, in one run, per frame size.

    python -m bench.render [--sizes 640x480,1024x768,1920x1080] [--meshes solver,paper,stereo]
                           [--frames 8] [--repeats 3] [--threads 1]

Meshes, per size (each a sequence of `--frames` meshes, rendered in order like a video):
- `solver`: `jaxwarp.correct_video` (default preset, true inputs) on a `make_scene` clip with four
  heads walking into the corners at 105 degrees; `paper`: the same with preset "paper" (33 x 25);
- `stereo`: the full stereographic mesh at 105 degrees (default mesh density), one frame;
- `bump`: the previous bench's mesh (70 % stereographic at 110 degrees plus a Gaussian bump).

Paths (ms per frame, median (min) over frames and passes, the paths interleaved frame by frame so
that each sees the same load; one OpenCV thread unless `--threads`):
- `old`: the previous `inverse_maps` (nodes half a cell apart, Newton, `cv2.resize`, edge strips
  extrapolated) and `cv2.remap` with float tables, a verbatim copy kept here for the comparison;
- `bounded`: `Renderer(tol_px=0.05)`, float tables (the default); `bounded-q`: fixed-point ones;
- `fast`: `Renderer(tol_px=None)`, the node interpolant without refinement, float tables;
- `remap` / `remap-f`: `cv2.remap` alone with fixed-point / float tables, the floor of any
  table-based path.
Error: |table - F^-1(o)| at every output pixel centre o against Newton to 1e-6 cells (fixed-point
tables decoded, so their 1/32 px rounding is in it); max over frames of the max, and the p99.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import cv2
import numpy as np

from jaxwarp.projection import focal_from_fov, stereographic_mesh, uniform_grid
from jaxwarp.render import Renderer, invert_points, warp_points


# -- the previous path, verbatim (jaxwarp.render before the Renderer) --------------------------
def _old_newton_uv(coef, rows, cols, u, v, ox, oy, tol, max_iter):
    cmax, rmax = float(cols - 2), float(rows - 2)
    active = np.arange(u.size)
    ua, va, oxa, oya = u, v, ox, oy
    for _ in range(max_iter):
        c = np.clip(np.floor(ua), 0.0, cmax)
        r = np.clip(np.floor(va), 0.0, rmax)
        a = ua - c
        b = va - r
        k = coef[(r * (cols - 1) + c).astype(np.intp)]
        fax = k[:, 2] + b * k[:, 6]
        fay = k[:, 3] + b * k[:, 7]
        fbx = k[:, 4] + a * k[:, 6]
        fby = k[:, 5] + a * k[:, 7]
        rx = oxa - (k[:, 0] + a * k[:, 2] + b * fbx)
        ry = oya - (k[:, 1] + a * k[:, 3] + b * fby)
        det = fax * fby - fbx * fay
        norm2 = fax * fax + fay * fay + fbx * fbx + fby * fby
        good = det > 1e-6 * norm2
        inv = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)
        du = (fby * rx - fbx * ry) * inv
        dv = (fax * ry - fay * rx) * inv
        if not np.all(good):
            bad = ~good
            du[bad] = rx[bad] / np.sqrt(np.maximum(norm2[bad] * 0.5, 1e-12))
            dv[bad] = ry[bad] / np.sqrt(np.maximum(norm2[bad] * 0.5, 1e-12))
        np.clip(du, -8.0, 8.0, out=du)
        np.clip(dv, -8.0, 8.0, out=dv)
        ua = ua + du
        va = va + dv
        u[active] = ua
        v[active] = va
        keep = np.maximum(np.abs(du), np.abs(dv)) >= tol
        if not np.any(keep):
            return
        active, ua, va, oxa, oya = active[keep], ua[keep], va[keep], oxa[keep], oya[keep]


def _old_invert(mesh, height, width, o, init, tol):
    rows, cols = mesh.shape[:2]
    gx, gy = width / (cols - 1), height / (rows - 1)
    p00 = mesh[:-1, :-1]
    coef = np.stack([p00, mesh[:-1, 1:] - p00, mesh[1:, :-1] - p00,
                     mesh[1:, 1:] - mesh[1:, :-1] - mesh[:-1, 1:] + p00], axis=2).reshape(-1, 8)
    shape = o.shape
    o = o.reshape(-1, 2)
    if init is None:
        from jaxwarp.render import warp_points

        init = 2.0 * o - warp_points(mesh, height, width, o)
    s0 = init.reshape(-1, 2)
    u, v = s0[:, 0] / gx, s0[:, 1] / gy
    _old_newton_uv(coef, rows, cols, u, v, o[:, 0].copy(), o[:, 1].copy(), tol, 30)
    return np.stack([u * gx, v * gy], axis=-1).reshape(shape)


def _old_node_axis(n_pix, step):
    n = max(2, int(round(n_pix / step)))
    return n, (np.arange(n, dtype=np.float64) + 0.5) * (n_pix / n)


def _old_extend_edges(img, n, n_pix, axis):
    q = (np.arange(n_pix) + 0.5) * (n / n_pix) - 0.5
    inside = np.nonzero((q >= 0) & (q <= n - 1))[0]
    lo, hi = inside[0], inside[-1]
    view = np.moveaxis(img, axis, 0)
    if lo > 0:
        slope = (view[lo + 1] - view[lo]) / (q[lo + 1] - q[lo])
        for p in range(lo):
            view[p] = view[lo] + (q[p] - q[lo]) * slope
    if hi < n_pix - 1:
        slope = (view[hi] - view[hi - 1]) / (q[hi] - q[hi - 1])
        for p in range(hi + 1, n_pix):
            view[p] = view[hi] + (q[p] - q[hi]) * slope


def old_inverse_maps(mesh, height, width):
    """The previous `inverse_maps` (default step: half the smaller cell side, 2 to 8 px)."""
    m = np.asarray(mesh, dtype=np.float64)
    rows, cols = m.shape[:2]
    step = float(np.clip(0.5 * min(width / (cols - 1), height / (rows - 1)), 2.0, 8.0))
    nx, xs = _old_node_axis(width, step)
    ny, ys = _old_node_axis(height, step)
    nodes = np.stack(np.meshgrid(xs, ys), axis=-1)
    cx, cxs = _old_node_axis(width, 4 * step)
    cy, cys = _old_node_axis(height, 4 * step)
    coarse_nodes = np.stack(np.meshgrid(cxs, cys), axis=-1)
    coarse = _old_invert(m, height, width, coarse_nodes, None, 1e-3)
    init = nodes + cv2.resize(coarse - coarse_nodes, (nx, ny), interpolation=cv2.INTER_LINEAR)
    tol = 1e-3 / max(width / (cols - 1), height / (rows - 1))
    src = _old_invert(m, height, width, nodes, init, tol)
    maps = []
    for ch in range(2):
        full = cv2.resize((src[..., ch] - 0.5).astype(np.float32), (width, height),
                          interpolation=cv2.INTER_LINEAR)
        _old_extend_edges(full, nx, width, axis=1)
        _old_extend_edges(full, ny, height, axis=0)
        maps.append(full)
    return maps[0], maps[1]


# -- meshes -----------------------------------------------------------------------------------
def solver_meshes(height: int, width: int, n: int, preset: str) -> np.ndarray:
    import jaxwarp
    from jaxwarp.synthetic import make_scene

    sc = make_scene(width, height, n, fov=105.0, heads=4, seed=1)
    res = jaxwarp.correct_video(sc.frames, sc.focal, faces=sc.faces, masks=sc.masks, lines=sc.lines,
                                preset=preset)
    return np.asarray(res.meshes, dtype=np.float64)


def stereo_mesh(height: int, width: int) -> np.ndarray:
    import jaxwarp

    cfg = jaxwarp.make_config("default", height=height, width=width)
    g = uniform_grid(height, width, cfg.rows, cfg.cols)
    return stereographic_mesh(g, height, width, focal_from_fov(105.0, height, width))[None]


def bump_mesh(height: int, width: int) -> np.ndarray:
    import jaxwarp

    cfg = jaxwarp.make_config("default", height=height, width=width)
    g = uniform_grid(height, width, cfg.rows, cfg.cols)
    m = g + 0.7 * (stereographic_mesh(g, height, width, focal_from_fov(110.0, height, width)) - g)
    sigma = 0.08 * width
    w = np.exp(-np.sum((g - [0.7 * width, 0.35 * height]) ** 2, axis=-1) / (2 * sigma**2))
    return (m + w[..., None] * (sigma * np.array([0.15, -0.1])))[None]


# -- measuring --------------------------------------------------------------------------------
def exact_tables(mesh: np.ndarray, height: int, width: int) -> np.ndarray:
    """F^-1 at every pixel centre by Newton to 1e-6 cells, minus 1/2. Newton from s = 2 o - F(o)
    can cycle between two cells across a sharp kink of F; a pixel it leaves more than 1e-4 px
    off is solved again from each neighbour's answer in turn, keeping the closest."""
    centres = np.stack(np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5), axis=-1)
    s = invert_points(mesh, height, width, centres, tol=1e-6, max_iter=50)
    miss = np.abs(warp_points(mesh, height, width, s) - centres).max(axis=-1)
    for shift in [(0, 1), (0, -1), (1, 0), (-1, 0), (0, 2), (0, -2), (2, 0), (-2, 0)]:
        bad = miss > 1e-4
        if not bad.any():
            break
        start = np.roll(s, shift, axis=(0, 1)) + centres - np.roll(centres, shift, axis=(0, 1))
        new = invert_points(mesh, height, width, centres[bad], init=start[bad], tol=1e-6, max_iter=50)
        m_new = np.abs(warp_points(mesh, height, width, new) - centres[bad]).max(axis=-1)
        better = m_new < miss[bad]
        idx = np.flatnonzero(bad)[better]
        s.reshape(-1, 2)[idx] = new[better]
        miss.reshape(-1)[idx] = m_new[better]
    return s - 0.5


def decode_fixed(map1, map2) -> np.ndarray:
    return np.stack([map1[..., 0] + (map2 & 31) / 32.0, map1[..., 1] + (map2 >> 5) / 32.0], -1)


class _Path:
    """One path's state over a clip: its Renderer (kept across frames, like a video) or none."""

    def __init__(self, name: str, h: int, w: int, exact: list):
        self.name, self.h, self.w = name, h, w
        self.renderer = None
        if name not in ("old", "remap", "remap-f"):
            self.renderer = Renderer(h, w, tol_px=None if name == "fast" else 0.05,
                                     fixed_point=name == "bounded-q")
        if name == "remap":
            self.exact = [cv2.convertMaps(e.astype(np.float32), None, cv2.CV_16SC2) for e in exact]
        elif name == "remap-f":
            self.exact = [(e.astype(np.float32), None) for e in exact]
        self.times, self.tables, self.refined = [], [], []

    def frame(self, n: int, mesh: np.ndarray, frame: np.ndarray, keep: bool) -> None:
        """Render frame n; time it; keep its table (float64, pixel-centre convention) if `keep`."""
        table = None
        if self.name in ("remap", "remap-f"):
            m1, m2 = self.exact[n]
            t0 = time.perf_counter()
            cv2.remap(frame, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            dt = time.perf_counter() - t0
        elif self.name == "old":
            t0 = time.perf_counter()
            mx, my = old_inverse_maps(mesh, self.h, self.w)
            cv2.remap(frame, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            dt = time.perf_counter() - t0
            if keep:
                table = np.stack([mx, my], -1).astype(np.float64)
        else:
            t0 = time.perf_counter()
            m1, m2 = self.renderer.maps(mesh)
            cv2.remap(frame, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            dt = time.perf_counter() - t0
            if keep:
                table = decode_fixed(m1, m2) if m2 is not None else m1.astype(np.float64)
            self.refined.append(self.renderer.stats.refined_pixels / (self.h * self.w))
        self.times.append(dt)
        if keep:
            self.tables.append(table)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="640x480,1024x768,1920x1080")
    ap.add_argument("--meshes", default="solver,paper,stereo,bump")
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (default: one core)")
    ap.add_argument("--paths", default="old,bounded,bounded-q,fast,remap,remap-f")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    paths = args.paths.split(",")
    print(f"load {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}; cv2 threads {args.threads}; "
          f"ms per frame: median (min) over {args.repeats} passes; error max / p99 px; "
          f"pixels refined")
    print(f"{'size':>9} {'mesh':>6} | " + " | ".join(paths) + " | old / bounded (median)")
    rng = np.random.default_rng(0)
    for size in args.sizes.split(","):
        width, height = map(int, size.split("x"))
        frame = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
        for kind in args.meshes.split(","):
            if kind == "solver":
                meshes = solver_meshes(height, width, args.frames, "default")
            elif kind == "paper":
                meshes = solver_meshes(height, width, args.frames, "paper")
            elif kind == "stereo":
                meshes = stereo_mesh(height, width)
            else:
                meshes = bump_mesh(height, width)
            exact = [exact_tables(m, height, width) for m in meshes]
            runs = [_Path(p, height, width, exact) for p in paths]
            # Interleaved frame by frame, so that every path sees the same load; the first pass
            # over the clip warms up and keeps the tables for the errors.
            for rep in range(args.repeats + 1):
                for n, mesh in enumerate(meshes):
                    for run in runs:
                        run.frame(n, mesh, frame, keep=rep == 0)
                if rep == 0:
                    for run in runs:
                        run.times.clear()
            cells, med = [], {}
            for run in runs:
                med[run.name] = 1e3 * statistics.median(run.times)
                cell = f"{med[run.name]:6.2f} ({1e3 * min(run.times):5.2f})"
                if run.tables and run.tables[0] is not None:
                    err = [np.linalg.norm(t - e, axis=-1) for t, e in zip(run.tables, exact)]
                    emax = max(float(e.max()) for e in err)
                    p99 = max(float(np.percentile(e, 99)) for e in err)
                    cell += f" {emax:5.3f}/{p99:5.3f}"
                if run.refined:
                    cell += f" {100 * np.mean(run.refined):4.1f}%"
                cells.append(cell)
            ratio = med.get("old", np.nan) / med.get("bounded", np.nan)
            print(f"{size:>9} {kind:>6} | " + " | ".join(cells) + f" | {ratio:5.2f}", flush=True)
    print(f"load {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} at the end")


if __name__ == "__main__":
    main()
