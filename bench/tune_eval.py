"""Solve and score synthetic scenes with the true faces, masks and lines (bench/tune.py,
bench/quality.py). Knows no scene set: callers bring their scenes.

`solve` runs a mode of `jaxwarp.solve` on the scene's frame data (no rendering of the output);
`fast=True` solves a full-mode clip of up to 128 frames as the one block full mode makes of it,
but with the solver compiled for the weights that the solver itself reads (smoothness, edge
bending, boundary, tolerance) only, so that a sweep over the weights that `stack_block` folds into
the block does not recompile; `check_fast` proves it gives full mode's meshes.
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxwarp import make_config, metrics
from jaxwarp.energy import bucket, frame_data, residuals, rows_bucket, stack_block
from jaxwarp.solve import FULL_MARGIN, FULL_SEGMENT, SlotAssigner, identity_start, pcg, solve_block
from jaxwarp.solve import solve_meshes, time_bucket

__all__ = ["config", "frame_datas", "solve", "check_fast", "score", "pool", "run",
           "cg_iterations", "METRICS"]

METRICS = ("face_error", "face_error_dropped", "face_error_present", "line_bend", "beside_bend",
           "wobble", "border")

# Config fields `stack_block` folds into the block; the solver compiled for `solve(fast=True)`
# has them at fixed values.
_FOLDED = dict(face=1.0, line=1.0, temporal=1.0, coherence=1.0, scale=1.0, normalise=False,
               line_taper_inner=0.0, line_taper_outer=0.0)


def config(scene, preset: str = "default", **overrides):
    return make_config(preset, height=scene.height, width=scene.width, **overrides)


def frame_datas(cfg, scene) -> list:
    """The scene's true faces, masks and lines as `FrameData`."""
    return [frame_data(cfg, scene.focal_at(i), scene.faces[i], scene.masks[i], scene.lines[i])
            for i in range(scene.n_frames)]


def _fast_full(cfg, fds):
    n = len(fds)
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in fds]
    T = time_bucket(n)
    F = bucket(max([max(s.values(), default=-1) + 1 for s in slots] + [0]), 2)
    block = stack_block(cfg, fds, slots, T, F, rows_bucket(fds))
    sol = solve_block(block, identity_start(block), cfg.replace(**_FOLDED))
    X = np.asarray(sol.X, np.float64)[:n]
    return np.asarray(block.grid, np.float64) + X, bool(sol.ok), float(sol.error_px)


def solve(cfg, fds, mode: str = "full", lookahead: int = 8, fast: bool = True):
    """Meshes (N, R, C, 2) of the frame data in `mode`, whether every solve converged, and the
    largest estimated vertex error, px."""
    if mode == "full" and fast and len(fds) <= FULL_SEGMENT + FULL_MARGIN:
        return _fast_full(cfg, fds)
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


@functools.partial(jax.jit, static_argnames=("cfg", "window"))
def _iterations(block, cfg, window):
    from jaxwarp.solve._core import _make_data, _mv, _pc  # the solve's own pieces

    data = _make_data(block, cfg, window)
    y0 = identity_start(block)
    _, vjp = jax.vjp(lambda y: residuals(y, block, cfg), y0)
    b = jax.tree.map(lambda v: -v, vjp(residuals(y0, block, cfg))[0])
    _, steps, err = pcg(lambda y: _mv(y, data, cfg), lambda y: _pc(y, data), b,
                        jax.tree.map(jnp.zeros_like, b), tol=cfg.tol_px, max_steps=cfg.max_iters)
    return steps, err


def cg_iterations(cfg, fds) -> int:
    """CG iterations of the one full-mode block of `fds` from the identity (Gauss-Newton's first,
    decisive step), or -1 where the solver's internals are not what this expects."""
    try:
        from jaxwarp.solve._core import _window
    except ImportError:
        return -1
    n = len(fds)
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in fds]
    F = bucket(max([max(s.values(), default=-1) + 1 for s in slots] + [0]), 2)
    block = stack_block(cfg, fds, slots, time_bucket(n), F, rows_bucket(fds))
    try:
        steps, _ = _iterations(block, cfg, _window(block, cfg))
    except (TypeError, AttributeError, ImportError):
        return -1
    return int(steps)
