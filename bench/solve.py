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
from jaxwarp.testing import assemble, paper_parameters, unflatten  # noqa: E402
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
        import scipy.sparse.linalg as spl

        A, b = assemble(block32, cfg)
        y = spl.spsolve((A.T @ A).tocsc(), A.T @ b)
        X, _ = unflatten(y, block32)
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
    args = ap.parse_args()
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
