"""Solve and score synthetic scenes with the true faces, masks and lines (bench/tune.py,
bench/quality.py). Knows no scene set: callers bring their scenes.

`solve` runs a mode of `jaxwarp.solve` on the scene's frame data (no rendering of the output);
`fast=True` solves a full-mode clip of up to FULL_BLOCK frames as the one block full mode makes of it
(track gaps filled as there),
but with the solver compiled for the weights that the solver itself reads (smoothness, edge
bending, boundary, tolerance) only, so that a sweep over the weights that `stack_block` folds into
the block does not recompile; `check_fast` proves it gives full mode's meshes.
"""

from __future__ import annotations

import time

import numpy as np

from jaxwarp import make_config, metrics
from jaxwarp.energy import bucket, frame_data, rows_bucket, stack_block
from jaxwarp.solve import (FULL_BLOCK, identity_start, prevent_folds, solve_block, solve_meshes,
                           time_bucket)
from jaxwarp.energy._data import MAX_ROWS_PER_QUAD
from jaxwarp.solve._driver import MIN_SLOTS
from jaxwarp.solve._frames import FrameStore
from jaxwarp.solve._gaps import MAX_GAP

__all__ = ["config", "frame_datas", "solve", "check_fast", "score", "pool", "run",
           "cg_iterations", "METRICS"]

METRICS = ("face_error", "face_error_dropped", "face_error_present", "line_bend", "beside_bend",
           "wobble", "border")

# Config fields `stack_block` folds into the block; the solver compiled for `solve(fast=True)`
# has them at fixed values.
_FOLDED = dict(face=1.0, line=1.0, temporal=1.0, coherence=1.0, scale=1.0, normalise=False,
               line_taper_inner=0.0, line_taper_outer=0.0, accel=1.0)


def config(scene, preset: str = "default", **overrides):
    return make_config(preset, height=scene.height, width=scene.width, **overrides)


def frame_datas(cfg, scene) -> list:
    """The scene's true faces, masks and lines as `FrameData`."""
    return [frame_data(cfg, scene.focal_at(i), scene.faces[i], scene.masks[i], scene.lines[i])
            for i in range(scene.n_frames)]


def _fast_full(cfg, fds):
    """Full mode's one block (clips of up to FULL_BLOCK frames): the frames with their track
    gaps filled as MeshSolver's full mode fills them, the block stacked with `cfg`, solved with
    the folded weights fixed; (meshes, converged, error px, CG iterations)."""
    n = len(fds)
    store = FrameStore(cfg, compact=False, fill=True, max_gap=MAX_GAP, hold=0)
    for fd in fds:
        store.add(fd)
    got = [store.frame(i) for i in range(n)]
    frames, slots = [g[0] for g in got], [g[1] for g in got]
    F = bucket(max([max(s.values(), default=-1) + 1 for s in slots] + [0]), MIN_SLOTS)
    block = stack_block(cfg, frames, slots, time_bucket(n), F,
                        min(rows_bucket(frames), MAX_ROWS_PER_QUAD))
    sol = solve_block(block, identity_start(block), cfg.replace(**_FOLDED))
    grid = np.asarray(block.grid, np.float64)
    X = np.stack([prevent_folds(grid, x)[0] for x in np.asarray(sol.X, np.float64)[:n]])
    return grid + X, bool(sol.ok), float(sol.error_px), int(sol.iterations)


def solve(cfg, fds, mode: str = "full", lookahead: int = 8, fast: bool = True):
    """Meshes (N, R, C, 2) of the frame data in `mode`, whether every solve converged, and the
    largest estimated vertex error, px."""
    if mode == "full" and fast and len(fds) <= FULL_BLOCK:
        return _fast_full(cfg, fds)[:3]
    sol = solve_meshes(cfg, fds, mode=mode, lookahead=lookahead, past=0)
    return sol.meshes, bool(sol.converged), float(np.max(sol.error_px))


def check_fast(cfg, fds, tol: float = 1e-3) -> float:
    """max |fast - full mode| over the vertices, px; raises if it exceeds tol."""
    a = _fast_full(cfg, fds)[0]
    b = solve_meshes(cfg, fds, mode="full").meshes
    err = float(np.abs(a - b).max())
    if err > tol:
        raise RuntimeError(f"the fast full-mode solve differs from solve_meshes by {err:.3g} px: "
                           f"the solver now reads a weight that stack_block folds in")
    return err


def score(scene, meshes) -> dict:
    """The scene's metrics (`METRICS`), and under "pool" what `pool` needs to sum up a set."""
    ev = metrics.evaluate(meshes, scene)
    out = {k: float(ev[k]) for k in METRICS}
    d = ev["details"]
    m = np.asarray(meshes)
    acc = np.linalg.norm(m[2:] - 2.0 * m[1:-1] + m[:-2], axis=-1).ravel() if len(m) > 2 else []
    fe = d["face_error"]
    dropped = scene.dropped if scene.dropped is not None else np.zeros_like(scene.visible)
    ok = np.isfinite(fe["warped"])
    out["pool"] = dict(far=d["line_bend"]["values"], beside=d["beside_bend"]["values"],
                       wobble=np.asarray(acc, np.float32), border=d["border"]["max"],
                       warped_dropped=float(np.sum(fe["warped"][ok & dropped])),
                       persp_dropped=float(np.sum(fe["perspective"][ok & dropped])),
                       warped_present=float(np.sum(fe["warped"][ok & ~dropped])),
                       persp_present=float(np.sum(fe["perspective"][ok & ~dropped])))
    return out


def pool(results: list[dict]) -> dict:
    """A set's numbers from its scenes' `score`s: face error mean and worst over scenes, the face
    error of the dropped-box head-frames and of the rest (over the whole set), far-line and
    beside-face bend p95 and wobble p99 over all the set's lines / vertices, the largest border."""
    fe = np.array([r["face_error"] for r in results], dtype=np.float64)
    cat = lambda k: np.concatenate([np.asarray(r["pool"][k], np.float64).ravel()  # noqa: E731
                                    for r in results])
    tot = {k: sum(r["pool"][k] for r in results) for k in
           ("warped_dropped", "persp_dropped", "warped_present", "persp_present")}
    pct = lambda v, q: float(np.percentile(v, q)) if v.size else float("nan")  # noqa: E731
    return {
        "face_error": float(np.nanmean(fe)), "face_worst": float(np.nanmax(fe)),
        "face_dropped": tot["warped_dropped"] / tot["persp_dropped"] if tot["persp_dropped"]
        else float("nan"),
        "face_present": tot["warped_present"] / tot["persp_present"],
        "far_bend": pct(cat("far"), 95), "beside_bend": pct(cat("beside"), 95),
        "wobble": pct(cat("wobble"), 99), "border": max(r["pool"]["border"] for r in results),
    }


def run(scene, preset: str = "default", mode: str = "full", lookahead: int = 8,
        fast: bool = True, **overrides) -> dict:
    """Solve one scene with the true inputs and score it; adds the solve time and convergence."""
    cfg = config(scene, preset, **overrides)
    fds = frame_datas(cfg, scene)
    t0 = time.perf_counter()
    meshes, ok, err = solve(cfg, fds, mode=mode, lookahead=lookahead, fast=fast)
    out = score(scene, meshes)
    out.update(seconds=time.perf_counter() - t0, converged=ok, error_px=err, meshes=meshes)
    return out


def cg_iterations(cfg, fds) -> int:
    """CG iterations of full mode's one block of `fds` (up to FULL_BLOCK frames), all
    Gauss-Newton steps together."""
    return _fast_full(cfg, fds)[3]
