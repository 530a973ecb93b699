"""Time the mesh solve alone (full mode), with its accuracy, against SciPy's LSMR.

For N frames at 1024x768 with two faces 260 px across moving toward the corners and a grid of wall
lines (bench/_problems.py), at the `paper` mesh (33x25) and the `default` mesh:
- compile time (first call minus a steady call) and steady ms per frame (median of repeats);
- the largest vertex error against a float64 reference of the same energy: a direct sparse solve
  of the normal equations of the assembled energy (paper mesh, N = 30), else our PCG in float64
  to 1e-9 px
  (itself checked against the direct solve in tests/test_solve_direct_reference.py);
- SciPy's LSMR (the paper's solver) on the same assembled energy, with scaled columns, at the
  loosest atol = btol that brings it within 0.01 px of the reference: time and vertex error.
  Twice: in our variables (similarities about the face centres) and in the paper's (about the
  image origin; `jaxwarp.testing.paper_parameters`, the same function after an affine
  change of variables, checked in tests/test_energy_paper_parameters.py).

    python -m bench.solve                 # N = 30, 100, 300, 1000
    python -m bench.solve --quick         # N = 30, 100
    python -m bench.solve --preconditioners   # the multigrid against H0, in one run (below)
    python -m bench.solve --jaxopt        # jaxopt's GaussNewton on the same residuals (bench extra)

--preconditioners compares the two preconditioners of the vertex block (Config.preconditioner:
"mg" the multigrid V-cycle, "h0" the exact inverse of the line- and face-free part) in the same
run: `full` at 1024x768 (default preset and mesh, N frames) with CG iterations, ms per frame and
the error against a float64 reference; the iterations over a small grid of weights (lambda_l,
lambda_f, lambda_t at the grid's corners); and a warm-started sequential K = 8 stream's CG
iterations per solve (`MeshSolver`).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax

jax.config.update("jax_enable_x64", True)  # only for the float64 reference; the solve is float32

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from bench._problems import problem  # noqa: E402

from jaxwarp.energy import rows_bucket, stack_block  # noqa: E402
from jaxwarp.testing import assemble, direct_solve, free_columns, paper_parameters, unflatten  # noqa: E402
from jaxwarp.solve import SlotAssigner, identity_start, solve_block, time_bucket  # noqa: E402
from jaxwarp.energy import bucket  # noqa: E402


def build(cfg, data, dtype):
    sa = SlotAssigner()
    slots = [sa.assign(fd.face_ids.tolist()) for fd in data]
    T = time_bucket(len(data))
    F = bucket(max(max(s.values(), default=-1) + 1 for s in slots), 2)
    return stack_block(cfg, data, slots, T, F, rows_bucket(data), dtype=dtype)


def timed_solve(block, cfg, repeats):
    y0 = identity_start(block)
    t0 = time.perf_counter()
    sol = solve_block(block, y0, cfg)
    jax.block_until_ready(sol.X)
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sol = solve_block(block, y0, cfg)
        jax.block_until_ready(sol.X)
        times.append(time.perf_counter() - t0)
    steady = float(np.median(times))
    return sol, first - steady, steady, times


def reference(block32, cfg, n, direct_ok):
    """float64 optimum: direct sparse solve (small N), or our PCG in float64 to 1e-9 px."""
    if direct_ok:
        A, b = assemble(block32, cfg)
        X, _ = unflatten(direct_solve(A, b, free_columns(block32, cfg)), block32)
        return X[:n], "direct"
    b64 = jax.tree.map(lambda a: a.astype(jnp.float64) if a.dtype == jnp.float32 else a, block32)
    cfg64 = cfg.replace(tol_px=1e-9, max_iters=4000)
    sol = solve_block(b64, identity_start(b64), cfg64)
    return np.asarray(sol.X)[:n], "pcg-f64"


def lsmr_scaled(A, b, block, n, Xref, target=0.01):
    """SciPy's LSMR on the column-scaled energy, with the loosest atol = btol (1e-4 ... 1e-10)
    whose answer is within `target` px of the reference: (X, seconds, iterations, tol)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spl

    norms = np.sqrt(np.asarray(A.multiply(A).sum(axis=0))).ravel()
    D = sp.diags(1.0 / np.where(norms > 0, norms, 1.0))
    AD = (A @ D).tocsr()
    for tol in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-10):
        t0 = time.perf_counter()
        out = spl.lsmr(AD, b, atol=tol, btol=tol, conlim=1e12, maxiter=20000)
        dt = time.perf_counter() - t0
        X, _ = unflatten(D @ out[0], block)
        if np.abs(X[:n] - Xref).max() <= target:
            break
    return X[:n], dt, int(out[2]), tol


def _solve_row(cfg, data, n, repeats, Xref=None):
    block = build(cfg, data, jnp.float32)
    sol, compile_s, steady, _ = timed_solve(block, cfg, repeats)
    X = np.asarray(sol.X, np.float64)[:n]
    err = float(np.abs(X - Xref).max()) if Xref is not None else float("nan")
    return dict(it=int(sol.iterations), ms=1e3 * steady / n, compile=compile_s, err=err,
                est=float(sol.error_px), ok=bool(sol.ok))


def compare_preconditioners(n: int, repeats: int, grid_n: int, stream_n: int,
                            parts=("full", "grid", "stream")):
    """The multigrid against H0, every number of one kind beside the other's from the same run."""
    kinds = ("h0", "mg")
    if "full" in parts:
        _compare_full(kinds, n, repeats)
    if "grid" in parts:
        _compare_grid(kinds, grid_n)
    if "stream" in parts:
        _compare_stream(kinds, stream_n)


def _compare_full(kinds, n, repeats):
    print(f"\n## preconditioners: full, default preset, 1024x768, N = {n} "
          f"(load {os.getloadavg()[0]:.1f})")
    print("| preconditioner | CG iterations | solve ms/frame | ratio to h0 | compile s |"
          " error vs f64 px | estimate px | ok |")
    print("|---|---|---|---|---|---|---|---|")
    cfg, data = problem(n, "default")
    Xref, kind = reference(build(cfg, data, jnp.float32), cfg.replace(preconditioner="h0"), n,
                           direct_ok=False)
    rows = {k: _solve_row(cfg.replace(preconditioner=k), data, n, repeats, Xref) for k in kinds}
    for k in kinds:
        r = rows[k]
        print(f"| {k} | {r['it']} | {r['ms']:.2f} | {r['ms'] / rows['h0']['ms']:.2f} | "
              f"{r['compile']:.1f} | {r['err']:.4f} | {r['est']:.4f} | {r['ok']} |", flush=True)


def _compare_grid(kinds, grid_n):
    print(f"\n## preconditioners over a weight grid: full, default mesh, N = {grid_n} "
          f"(load {os.getloadavg()[0]:.1f}); CG iterations (ms/frame)")
    print("| lambda_l | lambda_f | lambda_t | h0 | mg | mg/h0 time |")
    print("|---|---|---|---|---|---|")
    base = problem(grid_n, "default")[0]
    grid = [(base.line, base.face, base.temporal)] + [
        (l, f, t) for l in (64.0, 4096.0) for f in (4.0, 64.0) for t in (16.0, 256.0)]
    for lam_l, lam_f, lam_t in grid:
        cfg, data = problem(grid_n, "default", line=lam_l, face=lam_f, temporal=lam_t)
        r = {k: _solve_row(cfg.replace(preconditioner=k), data, grid_n, 1) for k in kinds}
        print(f"| {lam_l:g} | {lam_f:g} | {lam_t:g} | "
              + " | ".join(f"{r[k]['it']}{'' if r[k]['ok'] else ' (not ok)'} ({r[k]['ms']:.2f})"
                           for k in kinds)
              + f" | {r['mg']['ms'] / r['h0']['ms']:.2f} |", flush=True)


def _compare_stream(kinds, stream_n):
    from jaxwarp.solve import MeshSolver

    print(f"\n## preconditioners, sequential K = 8 stream (warm-started), default preset, "
          f"{stream_n} frames (load {os.getloadavg()[0]:.1f})")
    print("| preconditioner | solves | CG iterations per solve | max error px | converged |"
          " ms/frame (incl. compile) |")
    print("|---|---|---|---|---|---|")
    cfg, data = problem(stream_n, "default")
    for k in kinds:
        s = MeshSolver(cfg.replace(preconditioner=k), mode="sequential", lookahead=8,
                       n_frames=stream_n, cache=False)
        t0 = time.perf_counter()
        for fd in data:
            s.push(fd)
        list(s.finish())
        dt = time.perf_counter() - t0
        st = s.stats
        print(f"| {k} | {st.solves} | {st.iterations_per_solve:.1f} | {st.max_error_px:.4f} | "
              f"{st.converged} | {1e3 * dt / stream_n:.1f} |", flush=True)


def jaxopt_gauss_newton(block, cfg, n, Xref, target=0.01, repeats=1):
    """jaxopt's GaussNewton (unpreconditioned CG on J^T J, its default) on the same residual
    functions, with the fewest Gauss-Newton steps (1, 2, 4, ... 32) whose answer is within
    `target` px of the reference: (X, seconds, steps, error px)."""
    import jaxopt

    from jaxwarp.energy import residuals

    def fun(y):
        return jnp.concatenate([r.ravel() for r in residuals(y, block, cfg)])

    y0 = identity_start(block)
    for steps in (1, 2, 4, 8, 16, 32):
        solver = jaxopt.GaussNewton(residual_fun=fun, maxiter=steps, tol=0.0)
        run = jax.jit(lambda y: solver.run(y).params)
        jax.block_until_ready(run(y0))  # compile
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            X, _ = run(y0)
            jax.block_until_ready(X)
            times.append(time.perf_counter() - t0)
        X = np.asarray(X, np.float64)[:n]
        err = float(np.abs(X - Xref).max())
        if err <= target:
            break
    return X, float(np.median(times)), steps, err


def compare_jaxopt(sizes, repeats):
    """Ours against jaxopt's GaussNewton on the paper preset (soft border), same run."""
    print(f"\n## jaxopt GaussNewton against ours: paper preset, 1024x768 "
          f"(load {os.getloadavg()[0]:.1f})")
    print("| N | ours ms/frame | ours error px | jaxopt ms/frame | jaxopt error px |"
          " jaxopt GN steps | jaxopt / ours |")
    print("|---|---|---|---|---|---|---|")
    for n in sizes:
        cfg, data = problem(n, "paper")
        block = build(cfg, data, jnp.float32)
        sol, _, steady, _ = timed_solve(block, cfg, repeats)
        Xref, _ = reference(block, cfg, n, direct_ok=n <= 30)
        err = float(np.abs(np.asarray(sol.X, np.float64)[:n] - Xref).max())
        _, dt, steps, err_j = jaxopt_gauss_newton(block, cfg, n, Xref, repeats=repeats)
        print(f"| {n} | {1e3 * steady / n:.2f} | {err:.4f} | {1e3 * dt / n:.2f} | {err_j:.4f} | "
              f"{steps}{'' if err_j <= 0.01 else ' (not within 0.01 px)'} | "
              f"{dt / steady:.1f}x |", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="N = 30 and 100 only")
    ap.add_argument("--sizes", type=int, nargs="*", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-lsmr", action="store_true")
    ap.add_argument("--presets", nargs="*", default=["paper", "default"])
    ap.add_argument("--ref-max-n", type=int, default=None,
                    help="skip the float64 reference above this N (the table then gives the "
                         "solver's own error estimate, marked 'est.')")
    ap.add_argument("--preconditioners", action="store_true",
                    help="compare the multigrid and H0 preconditioners (only that)")
    ap.add_argument("--pc-n", type=int, default=30, help="--preconditioners: full mode's N")
    ap.add_argument("--grid-n", type=int, default=8, help="--preconditioners: the grid's N")
    ap.add_argument("--stream-n", type=int, default=40, help="--preconditioners: the stream")
    ap.add_argument("--pc-parts", nargs="*", default=["full", "grid", "stream"],
                    help="--preconditioners: which comparisons (full, grid, stream)")
    ap.add_argument("--jaxopt", action="store_true",
                    help="ours against jaxopt's GaussNewton, paper preset (only that)")
    args = ap.parse_args()
    if args.jaxopt:
        print(f"# bench/solve.py --jaxopt ({platform.processor() or platform.machine()}, "
              f"{os.cpu_count()} cores, jax {jax.__version__})")
        compare_jaxopt(args.sizes or [30], args.repeats)
        return
    if args.preconditioners:
        print(f"# bench/solve.py --preconditioners ({platform.processor() or platform.machine()}, "
              f"{os.cpu_count()} cores, jax {jax.__version__})")
        compare_preconditioners(args.pc_n, args.repeats, args.grid_n, args.stream_n,
                                args.pc_parts)
        return
    sizes = args.sizes or ([30, 100] if args.quick else [30, 100, 300, 1000])
    print(f"# bench/solve.py  ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, jax {jax.__version__}, load {os.getloadavg()[0]:.1f})")
    print("| mesh | N | compile s | solve ms/frame (median) | error vs f64 ref px | ref |"
          " LSMR scaled ms/frame | LSMR error px | LSMR iters | speed-up |"
          " LSMR scaled, paper's variables, ms/frame | its error px | its iters | speed-up |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for preset in args.presets:
        for n in sizes:
            cfg, data = problem(n, preset)
            block = build(cfg, data, jnp.float32)
            sol, compile_s, steady, _ = timed_solve(block, cfg, args.repeats)
            X = np.asarray(sol.X, np.float64)[:n]
            if args.ref_max_n is not None and n > args.ref_max_n:
                Xref, kind, err = None, "est.", float(sol.error_px)
            else:
                Xref, kind = reference(block, cfg, n, direct_ok=preset == "paper" and n <= 30)
                err = float(np.abs(X - Xref).max())
            lsmr_cols = ("–",) * 8
            if preset == "paper" and n <= 300 and not args.no_lsmr and Xref is not None:
                A, b = assemble(block, cfg)
                lsmr_cols = ()
                for AA, bb in ((A, b), paper_parameters(A, b, block)[:2]):
                    Xl, dt_l, it, tol = lsmr_scaled(AA, bb, block, n, Xref)
                    err_l = float(np.abs(Xl - Xref).max())
                    lsmr_cols += (f"{1e3 * dt_l / n:.1f}", f"{err_l:.4f}", f"{it} (tol {tol:g})",
                                  f"{dt_l / steady:.1f}x")
            print(f"| {preset} {cfg.cols}x{cfg.rows} | {n} | {compile_s:.1f} | "
                  f"{1e3 * steady / n:.2f} | {err:.4f} | {kind} | " + " | ".join(lsmr_cols)
                  + " |", flush=True)


if __name__ == "__main__":
    main()
