"""How much quality does a short lookahead cost? Every mode against ground truth, at 640x480.

    python -m bench.latency            # the full comparison, N = 40 (about 1 h on 2 cores at load 10)
    python -m bench.latency --quick    # small N, a few configurations (< 3 min)

Scenes (`jaxwarp.synthetic.make_scene`, exact ground truth, the default preset's 65 x 49 mesh):

- `enter`: heads that enter quickly from the frame corners (a clip whose heads leave through the
  corners, played backwards: every array of the ground truth is reversed with it) and whose boxes
  drop out for two frames about every 20 frames (`drop_boxes=True`);
- `drops` (`--scenes enter,drops`; not in the default run, which would then take ~40 min): heads
  moving from the centre toward the corners, with dropped boxes.

Methods: per_frame (Shih et al. 2019, no temporal terms), shih-fir (per_frame meshes through the
7-tap binomial FIR of `jaxwarp.baselines`, 3 frames of delay), sequential with K lookahead frames
(Eq. temporal_term_seq plus K frames), the same with a stride S (one solve emits S frames, so
frame n + j of a run sees K - j frames ahead; the latency stays K), window with P past frames
held at their emitted meshes and K lookahead frames, full, and full and sequential K = 8 without
the gap filling of face tracks (`fill_gaps=False`). Every method runs through
`jaxwarp.solve.MeshSolver`.

Per method: face error (the ratio of `jaxwarp.metrics.face_error`; overall, over the head-frames
whose box was dropped and over the rest), line bend p95 (px), wobble p99 (px), the lookahead
latency in frames and in ms at 30 fps (the compute time comes on top), the compute ms per frame
(the median over the frames of a streaming run, compiles excluded; for full the whole solve / N,
second run), the CG iterations per solve (mean; a streaming solve is warm-started from the last
one), and the largest and the median vertex distance from the full solution (px).

Writes bench/results/latency.md, latency.png and latency.json (`--quick`: latency_quick.*).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
from bench._common import git_commit  # noqa: E402

import jax  # noqa: E402

import jaxwarp  # noqa: E402
from jaxwarp import metrics  # noqa: E402
from jaxwarp.baselines import fir_filter_meshes, fir_taps  # noqa: E402
from jaxwarp.solve import MeshSolver, compile_count, solve_block  # noqa: E402
from jaxwarp.synthetic import make_scene  # noqa: E402

RESULTS = os.path.join(ROOT, "bench", "results")


FPS = 30.0
FULL_GRID = dict(
    sequential=(0, 2, 4, 8, 16),
    windows=((2, 4), (4, 4), (8, 8), (16, 8)),  # (P, K)
    # (stride S, lookaheads K): sequential emitting S frames per solve
    strides=((2, (8,)), (4, (4, 8, 16)), (8, (8,))),
    unfilled=(("full", 0), ("sequential", 8)),  # (mode, K) without gap filling
)
QUICK_GRID = dict(sequential=(0, 4), windows=((2, 4),), strides=((4, (4,)),),
                  unfilled=(("full", 0),))


# ------------------------------------------------------------------------------------------------
# scenes
# ------------------------------------------------------------------------------------------------


def reversed_scene(sc):
    """The same clip played backwards (every per-frame array of the ground truth reversed)."""
    rev = lambda a: a[::-1].copy() if isinstance(a, np.ndarray) else list(a)[::-1]  # noqa: E731
    focal = sc.focal if np.ndim(sc.focal) == 0 else rev(np.asarray(sc.focal))
    return dataclasses.replace(
        sc, frames=rev(sc.frames), focal=focal, faces=rev(sc.faces), masks=rev(sc.masks),
        lines=rev(sc.lines), landmarks=rev(sc.landmarks), stereo_landmarks=rev(sc.stereo_landmarks),
        head_radius=rev(sc.head_radius), head_centres=rev(sc.head_centres), visible=rev(sc.visible),
        line_points=rev(sc.line_points), head_positions=rev(sc.head_positions))


def make_scenes(n: int, names=("enter",)) -> dict:
    # motion 1.7: the heads pass the corners (frac up to 1.24 of the way from the centre to the
    # corner) at about 8 px/frame at N = 48; played backwards they come in through the corners.
    out = {}
    if "enter" in names:
        out["enter"] = reversed_scene(make_scene(640, 480, n, heads=3, motion=1.7, drop_boxes=True,
                                                 seed=2))
    if "drops" in names:
        out["drops"] = make_scene(640, 480, n, heads=3, motion=1.0, drop_boxes=True, seed=1)
    return out


def dropped_mask(sc) -> np.ndarray:
    """(N, K) head-frames whose head is in view but has no box (a dropped detection)."""
    present = np.zeros_like(sc.visible)
    for n, boxes in enumerate(sc.faces):
        for tid, *_ in boxes:
            present[n, tid] = True
    return sc.visible & ~present


def no_lines(fd):
    """The frame data without line pieces (per_frame ignores lines; see the report's bug note)."""
    return dataclasses.replace(fd, line_quad=np.zeros((0, 2), fd.line_quad.dtype),
                               line_coef=np.zeros((0, 4)), line_normal=np.zeros((0, 2)))


# ------------------------------------------------------------------------------------------------
# methods
# ------------------------------------------------------------------------------------------------


def run_stream(cfg, data, mode, past, lookahead, stride=1, fill=None):
    """Stream the frames through a MeshSolver: (meshes, per-emitted-frame seconds, compiles,
    converged, CG iterations per solve). A push that emits S frames counts its time as S frames
    of dt / S each."""
    s = MeshSolver(cfg, mode=mode, past=past, lookahead=lookahead, stride=stride,
                   n_frames=len(data), fill_gaps=fill)
    per_frame, out = [], []
    for fd in data:
        t = time.perf_counter()
        got = s.push(fd)
        dt = time.perf_counter() - t
        per_frame.extend([dt / max(len(got), 1)] * len(got))
        out += got
    it = s.finish()
    while True:  # the rest one at a time: a full-mode block's time goes to its frames
        t = time.perf_counter()
        e = next(it, None)
        if e is None:
            break
        per_frame.append(time.perf_counter() - t)
        out.append(e)
    st = s.stats
    return (np.stack([e.mesh for e in out]), per_frame, st.compiles, st.converged,
            st.iterations_per_solve)


def run_full(cfg, data, fill=None):
    run_stream(cfg, data, "full", 0, 0, fill=fill)  # compiles (first time at this size)
    t = time.perf_counter()
    meshes, _, comp, ok, its = run_stream(cfg, data, "full", 0, 0, fill=fill)
    dt = time.perf_counter() - t
    return meshes, [dt / len(data)] * len(data), comp, ok, its


def methods(grid):
    """(label, mode, P, K, stride S, fill gaps) of every configuration."""
    yield "per_frame", "per_frame", 0, 0, 1, None
    yield "shih-fir", "shih-fir", 0, 0, 1, None
    for k in grid["sequential"]:
        yield f"sequential K={k}", "sequential", 0, k, 1, None
    for stride, ks in grid.get("strides", ()):
        for k in ks:
            yield f"sequential K={k} S={stride}", "sequential", 0, k, stride, None
    for p, k in grid["windows"]:
        yield f"window P={p} K={k}", "window", p, k, 1, None
    for mode, k in grid.get("unfilled", ()):
        label = "full" if mode == "full" else f"{mode} K={k}"
        yield f"{label}, no gap filling", mode, 0, k, 1, False
    yield "full", "full", 0, 0, 1, None


def latency_frames(mode, k, n):
    if mode == "full":
        return n - 1  # the whole clip must be in before the first frame comes out
    if mode == "shih-fir":
        return fir_taps(None).size // 2
    return k if mode in ("sequential", "window") else 0


def scores(meshes, sc, dropped, full_meshes):
    ev = metrics.evaluate(meshes, sc)
    fe = ev["details"]["face_error"]
    w, p = fe["warped"], fe["perspective"]
    fe_drop = float(np.nansum(w[dropped]) / np.nansum(p[dropped])) if dropped.any() else np.nan
    rest = ~dropped & np.isfinite(w) & np.isfinite(p)
    fe_rest = float(np.nansum(w[rest]) / np.nansum(p[rest]))
    out = dict(face_error=ev["face_error"], face_error_dropped=fe_drop, face_error_rest=fe_rest,
               line_bend_p95=ev["line_bend"], wobble_p99=ev["wobble"])
    if full_meshes is not None:
        d = np.linalg.norm(meshes - full_meshes, axis=-1)
        out.update(vs_full_max=float(d.max()), vs_full_median=float(np.median(d)))
    return out


def run_scene(name, sc, grid, log):
    cfg = jaxwarp.make_config("default", height=sc.height, width=sc.width)
    data = [jaxwarp.frame_data(cfg, sc.focal_at(i), sc.faces[i], sc.masks[i], sc.lines[i])
            for i in range(sc.n_frames)]
    dropped = dropped_mask(sc)
    n = sc.n_frames
    log(f"scene {name}: {n} frames {sc.width}x{sc.height}, mesh {cfg.cols}x{cfg.rows}, "
        f"{int(sc.visible.sum())} visible head-frames, {int(dropped.sum())} with the box dropped")
    full_meshes, t_full, comp, ok, its_full = run_full(cfg, data)
    rows = []
    per_frame_cache = None
    for label, mode, p, k, stride, fill in methods(grid):
        t0 = time.perf_counter()
        if mode == "full" and fill is None:
            meshes, times, compiles, conv, its = full_meshes, t_full, comp, ok, its_full
        elif mode == "full":
            meshes, times, compiles, conv, its = run_full(cfg, data, fill=fill)
        elif mode in ("per_frame", "shih-fir"):
            if per_frame_cache is None:
                per_frame_cache = run_stream(cfg, [no_lines(fd) for fd in data], "per_frame", 0, 0)
            meshes, times, compiles, conv, its = per_frame_cache
            if mode == "shih-fir":
                t = time.perf_counter()
                meshes = fir_filter_meshes(meshes)
                fir_ms = (time.perf_counter() - t) / n
                times = [x + fir_ms for x in times]
                compiles = 0
        else:
            meshes, times, compiles, conv, its = run_stream(cfg, data, mode, p, k, stride, fill)
        lat = latency_frames(mode, k, n)
        ms = 1e3 * statistics.median(times)
        row = dict(scene=name, method=label, mode=mode, P=p, K=k, S=stride, latency_frames=lat,
                   fill=fill is None, latency_ms=1e3 * lat / FPS, compute_ms=ms,
                   compute_ms_mean=1e3 * float(np.mean(times)), compiles=compiles,
                   converged=bool(conv), iterations=its,
                   **scores(meshes, sc, dropped, full_meshes))
        rows.append(row)
        log(f"  {label:28s} face {row['face_error']:.3f} (dropped {row['face_error_dropped']:.3f}, "
            f"rest {row['face_error_rest']:.3f}) bend {row['line_bend_p95']:.3f} wobble "
            f"{row['wobble_p99']:.4f} |d full| max {row['vs_full_max']:.2f} med "
            f"{row['vs_full_median']:.2f} px  {ms:.0f} ms/frame  {its:.1f} it/solve  compiles "
            f"{compiles}  [{time.perf_counter() - t0:.0f} s, load {os.getloadavg()[0]:.1f}]")
    return rows


# ------------------------------------------------------------------------------------------------
# --extra: a forecast of the faces over a longer horizon than the real lookahead (bench-side)
# ------------------------------------------------------------------------------------------------


def forecast_boxes(faces, m, h):
    """Frame m's boxes moved on by h frames at the velocity between frames m - 1 and m (0 for a
    track not in both)."""
    prev = {b[0]: np.array(b[1:]) for b in faces[m - 1]} if m > 0 else {}
    out = []
    for tid, *box in faces[m]:
        box = np.array(box)
        v = box - prev[tid] if tid in prev else np.zeros(4)
        out.append((tid, *(box + h * v)))
    return out


def run_forecast(cfg, sc, data, K, H):
    """Sequential with K real lookahead frames and H forecast frames after them.

    Frame n is solved with frames n .. m = min(n + K, N - 1) (real) and H virtual frames m + 1 ..
    m + H whose faces are frame m's boxes moved on at constant velocity (regions: the 2x boxes,
    no mask; lines: frame m's). Frame n - 1 is held at its emitted mesh, as in sequential. The
    block has a fixed T = K + H + 1 (fewer real frames near the end: more forecast ones).
    Returns (meshes, per-frame seconds, compiles, converged)."""
    import jax.numpy as jnp

    from jaxwarp.energy import bucket, rows_bucket, stack_block
    from jaxwarp.solve._core import identity_start
    from jaxwarp.solve import SlotAssigner

    n_frames = len(data)
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in data]
    T = K + H + 1
    grid = jaxwarp.projection.uniform_grid(cfg.height, cfg.width, cfg.rows, cfg.cols)
    F, Kr = 2, 1
    c0 = compile_count()
    meshes, times, ok = [], [], True
    prev = None  # (X, theta, slots) of frame n - 1
    warm = None
    for n in range(n_frames):
        t = time.perf_counter()
        m = min(n + K, n_frames - 1)
        frames = data[n:m + 1]
        fslots = slots[n:m + 1]
        for h in range(1, T - len(frames) + 1):
            fb = forecast_boxes(sc.faces, m, h)
            fd = jaxwarp.frame_data(cfg, sc.focal_at(m), fb, None, sc.lines[m])
            frames.append(fd)
            fslots.append({tid: slots[m][tid] for tid in fd.face_ids.tolist()})
        F = max(F, bucket(max([max(d.values(), default=-1) + 1 for d in fslots] + [0]), 2))
        Kr = max(Kr, rows_bucket(frames))
        kw = {}
        if prev is not None:
            th = np.tile([1.0, 0, 0, 0], (F, 1))
            th[: prev[1].shape[0]] = prev[1][:F]
            kw = dict(prev_x=prev[0], prev_theta=th, prev_tracks=prev[2])
        block = stack_block(cfg, frames, fslots, T, F, Kr, **kw)
        y0 = identity_start(block)
        if warm is not None:
            X0, th0 = np.array(y0[0]), np.array(y0[1])
            X0[:-1] = warm[0][1:]
            X0[-1] = warm[0][-1]
            k = min(F, warm[1].shape[1])
            th0[:-1, :k] = warm[1][1:, :k]
            y0 = (jnp.asarray(X0), jnp.asarray(th0))
        sol = solve_block(block, y0, cfg)
        X, theta = np.asarray(sol.X, np.float64), np.asarray(sol.theta, np.float64)
        ok &= bool(sol.ok)
        warm = (X, theta)
        prev = (X[0], theta[0], slots[n])
        meshes.append(grid + X[0])
        times.append(time.perf_counter() - t)
    return np.stack(meshes), times, compile_count() - c0, ok


EXTRA = ((0, 0), (2, 0), (0, 4), (2, 4), (2, 6), (4, 4))  # (K, H); H = 0 checks the loop


def run_extra(rows, n, names, log):
    """Forecast rows for the scenes in rows; H = 0 must reproduce the library's sequential."""
    out = []
    for name, sc in make_scenes(n, names).items():
        cfg = jaxwarp.make_config("default", height=sc.height, width=sc.width)
        data = [jaxwarp.frame_data(cfg, sc.focal_at(i), sc.faces[i], sc.masks[i], sc.lines[i])
                for i in range(sc.n_frames)]
        full_meshes = jaxwarp.solve_meshes(cfg, data, mode="full").meshes
        dropped = dropped_mask(sc)
        for K, H in EXTRA:
            meshes, times, compiles, conv = run_forecast(cfg, sc, data, K, H)
            label = f"sequential K={K} + forecast {H}" if H else f"sequential K={K} (bench loop)"
            row = dict(scene=name, method=label, mode="forecast", P=0, K=K, H=H, latency_frames=K,
                       latency_ms=1e3 * K / FPS, compute_ms=1e3 * statistics.median(times),
                       compute_ms_mean=1e3 * float(np.mean(times)), compiles=compiles,
                       converged=bool(conv), **scores(meshes, sc, dropped, full_meshes))
            ref = next((r for r in rows if r["scene"] == name and r["mode"] == "sequential"
                        and r["K"] == K), None)
            log(f"  {label:30s} face {row['face_error']:.3f} (dropped {row['face_error_dropped']:.3f}) "
                f"bend {row['line_bend_p95']:.3f} wobble {row['wobble_p99']:.4f} |d full| max "
                f"{row['vs_full_max']:.2f} med {row['vs_full_median']:.2f}  {row['compute_ms']:.0f} "
                f"ms/frame" + (f"  [library sequential K={K}: face {ref['face_error']:.3f} wobble "
                               f"{ref['wobble_p99']:.4f}]" if ref and not H else ""))
            out.append(row)
    return out


# ------------------------------------------------------------------------------------------------
# output
# ------------------------------------------------------------------------------------------------


def fmt(v, spec):
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def _full(rs):
    return next(r for r in rs if r["mode"] == "full" and r.get("fill", True))


def table(rows) -> str:
    head = ("| scene | method | latency (frames) | latency @30 fps (ms) | face error | face error, "
            "dropped boxes / rest | line bend p95 (px) | wobble p99 (px) | compute (ms/frame) | "
            "CG it / solve | max / median vertex diff from full (px) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lat = f"{r['latency_frames']} (clip)" if r["mode"] == "full" else str(r["latency_frames"])
        latms = "whole clip" if r["mode"] == "full" else fmt(r["latency_ms"], ".0f")
        ratio = (r["face_error_dropped"] / r["face_error_rest"]
                 if r.get("face_error_rest") else float("nan"))
        lines.append(
            f"| {r['scene']} | {r['method']} | {lat} | {latms} | {fmt(r['face_error'], '.3f')} | "
            f"{fmt(r['face_error_dropped'], '.3f')} / {fmt(r.get('face_error_rest'), '.3f')} "
            f"({fmt(ratio, '.2f')}x) | {fmt(r['line_bend_p95'], '.3f')} | "
            f"{fmt(r['wobble_p99'], '.4f')} | {fmt(r['compute_ms'], '.0f')} | "
            f"{fmt(r.get('iterations'), '.1f')} | "
            f"{fmt(r['vs_full_max'], '.2f')} / {fmt(r['vs_full_median'], '.2f')} |")
    return "\n".join(lines)


TARGET_WINDOWS = ((2, 4), (4, 4), (8, 8))


def verdict(rows) -> list[str]:
    """The targets: window (P, K) in TARGET_WINDOWS within 10 % of full on face error and wobble
    in every scene; face error in the dropped-box frames <= 1.2x the rest (full and sequential
    K = 8), and no wobble rise from the gaps (against the same mode without gap filling)."""
    out = []
    for scene in dict.fromkeys(r["scene"] for r in rows):
        rs = [r for r in rows if r["scene"] == scene]
        full = _full(rs)
        rel = lambda r: (r["face_error"] / full["face_error"] - 1,  # noqa: E731
                         r["wobble_p99"] / full["wobble_p99"] - 1)
        desc = lambda r: (f"{r['method']} ({rel(r)[0]:+.1%} face, {rel(r)[1]:+.1%} wobble, "  # noqa: E731
                          f"{r['compute_ms']:.0f} ms/frame)")
        line = (f"- **{scene}**: full has face error {full['face_error']:.3f} and wobble p99 "
                f"{full['wobble_p99']:.4f} px. ")
        wins = [r for r in rs if r["mode"] == "window" and (r["P"], r["K"]) in TARGET_WINDOWS]
        good = [r for r in wins if max(rel(r)) <= 0.10]
        line += "Windows: " + ", ".join(desc(r) for r in wins) + ". "
        line += (f"**Window target met** for {', '.join(r['method'] for r in good)}"
                 + (f", missed for {', '.join(r['method'] for r in wins if r not in good)}. "
                    if len(good) < len(wins) else ". ")) if good else "**Window target missed.** "
        for mode, label in (("full", "full"), ("sequential", "sequential K=8")):
            on = next((r for r in rs if r["method"] == label), None)
            off = next((r for r in rs if r["method"] == f"{label}, no gap filling"), None)
            if on is None or not on.get("face_error_rest") or not np.isfinite(
                    on["face_error_dropped"]):
                continue
            ratio = on["face_error_dropped"] / on["face_error_rest"]
            line += (f"{label}: dropped-box frames at {ratio:.2f}x the rest "
                     f"({'met' if ratio <= 1.2 else 'missed'}, target <= 1.2x)")
            if off is not None:
                r_off = off["face_error_dropped"] / off["face_error_rest"]
                line += (f", {r_off:.2f}x without gap filling; wobble {on['wobble_p99']:.4f} px "
                         f"against {off['wobble_p99']:.4f} without")
            line += ". "
        out.append(line)
    return out


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    keys = [("face_error", "face error (ratio to input, lower is better)"),
            ("wobble_p99", "wobble p99 (px)"), ("line_bend_p95", "line bend p95 (px)")]
    fig, axes = plt.subplots(len(scenes), len(keys), figsize=(5.2 * len(keys), 3.9 * len(scenes)),
                             squeeze=False)
    for si, scene in enumerate(scenes):
        rs = [r for r in rows if r["scene"] == scene]
        full = _full(rs)
        fams = {}
        for r in rs:
            if not r.get("fill", True):
                continue
            if r["mode"] == "sequential" and r.get("S", 1) > 1:
                fams.setdefault(f"sequential, stride S={r['S']}", []).append(r)
            elif r["mode"] == "sequential":
                fams.setdefault("sequential (P=0)", []).append(r)
            elif r["mode"] == "window":
                fams.setdefault("window (P, K)", []).append(r)
        for ki, (key, label) in enumerate(keys):
            ax = axes[si, ki]
            for fam, fr in fams.items():
                fr = sorted(fr, key=lambda r: r["latency_ms"])
                ls = "o-" if fam != "window (P, K)" else "D"
                ax.plot([r["latency_ms"] for r in fr], [r[key] for r in fr], ls, label=fam)
                if fam == "window (P, K)":
                    for r in fr:
                        ax.annotate(f"P={r['P']}", (r["latency_ms"], r[key]), fontsize=6)
            for r, m in ((next(r for r in rs if r["mode"] == "per_frame"), "s"),
                         (next(r for r in rs if r["mode"] == "shih-fir"), "^")):
                ax.plot([r["latency_ms"]], [r[key]], m, color="k", mfc="none", label=r["method"])
            for r in rs:
                if not r.get("fill", True) and r["mode"] != "full":
                    ax.plot([r["latency_ms"]], [r[key]], "x", ms=8, mew=2, color="C6",
                            label=r["method"])
            ax.axhline(full[key], color="r", ls="--", label="full (whole clip)")
            nofill = next((r for r in rs if r["mode"] == "full" and not r.get("fill", True)), None)
            if nofill is not None:
                ax.axhline(nofill[key], color="r", ls=":", label="full, no gap filling")
            if key != "line_bend_p95":
                ax.axhspan(full[key], 1.1 * full[key], color="r", alpha=0.08, label="full + 10 %")
            ax.set_xlabel("lookahead latency (ms at 30 fps)")
            ax.set_ylabel(label)
            ax.set_title(f"{scene}: {key}")
            if key != "line_bend_p95":
                ax.set_yscale("log")
            ax.grid(alpha=0.3)
        axes[si, 0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(rows, meta, out, stem):
    plot(rows, os.path.join(out, stem + ".png"))
    md = [f"# Lookahead latency against quality ({'quick' if meta['quick'] else 'full'} run)", "",
          f"`{meta['cmd']}` at commit {meta.get('commit', 'unknown')} — {meta['n']} frames per scene at 640x480, default preset (65 x 49 mesh, "
          f"tol {jaxwarp.Config.tol_px:g} px), {meta['cores']} cores, load average "
          f"{meta['load0']:.1f} at start and {meta['load1']:.1f} at the end, {meta['seconds'] / 60:.0f} "
          f"min (a load above the core count inflates the compute times).", "",
          "Latency is the lookahead only (K frames at 30 fps; shih-fir: the FIR's 3-frame delay); the "
          "compute time per frame comes on top (measured under the load above: compare the quality "
          "columns, which do not depend on the load). Face error: 1 = the uncorrected input, 0 = the "
          "stereographic ground truth; 'dropped boxes / rest' is the same ratio over the head-frames "
          "whose box was dropped and over the others. A window holds its P past frames at their "
          "emitted meshes; under the paper's first-difference temporal and coherence terms only "
          "frame n - 1 of them enters the energy, so window P, K solves what sequential K solves. "
          "CG it / solve: the mean CG iterations of a block solve (streaming: warm-started from "
          "the previous solve, shifted).", "",
          table(rows), "", "## Target", "", *verdict(rows), "",
          f"![quality against latency]({stem}.png)", ""]
    with open(os.path.join(out, stem + ".md"), "w") as fh:
        fh.write("\n".join(md))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 20, a few configurations")
    ap.add_argument("--frames", type=int, default=None, help="frames per scene (default 40; quick 20)")
    ap.add_argument("--scenes", default="enter", help="comma list of scenes: enter, drops")
    ap.add_argument("--out", default=RESULTS)
    ap.add_argument("--extra", action="store_true",
                    help="(re)run only the forecast experiment (bench-side sequential with "
                         "constant-velocity face forecasts; an earlier round's experiment, not "
                         "in the default run) into the existing .json, then rewrite")
    ap.add_argument("--replot", action="store_true",
                    help="only rewrite the .md and .png from the existing .json")
    args = ap.parse_args(argv)
    n = args.frames or (20 if args.quick else 40)
    grid = QUICK_GRID if args.quick else FULL_GRID
    os.makedirs(args.out, exist_ok=True)
    stem = "latency_quick" if args.quick else "latency"
    logs = []

    def log(msg):
        print(msg, flush=True)
        logs.append(msg)

    if args.replot or args.extra:
        with open(os.path.join(args.out, stem + ".json")) as fh:
            saved = json.load(fh)
        if args.extra:
            rows = [r for r in saved["rows"] if r["mode"] != "forecast"]
            names = tuple(dict.fromkeys(r["scene"] for r in rows))
            rows += run_extra(rows, saved["meta"]["n"], names, log)
            saved["rows"] = rows
            if git_commit() != saved["meta"].get("commit"):
                log(f"note: the main rows are from commit {saved['meta'].get('commit')}, these "
                    f"from {git_commit()}")
            saved["log"] = saved.get("log", []) + logs
            with open(os.path.join(args.out, stem + ".json"), "w") as fh:
                json.dump(saved, fh, indent=1)
        write_outputs(saved["rows"], saved["meta"], args.out, stem)
        return 0
    t0 = time.time()
    commit = git_commit()  # the code this process imports now
    load0 = os.getloadavg()
    log(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average "
        f"{load0[0]:.2f} / {load0[1]:.2f} / {load0[2]:.2f} at start; jax {jax.__version__}, jaxwarp {jaxwarp.__version__}")
    scenes = make_scenes(n, tuple(args.scenes.split(",")))
    rows = []
    for name, sc in scenes.items():
        rows.extend(run_scene(name, sc, grid, log))
    load1 = os.getloadavg()
    log(f"done in {time.time() - t0:.0f} s; load average {load1[0]:.2f} / {load1[1]:.2f} / "
        f"{load1[2]:.2f} at the end")
    cmd = "python -m bench.latency" + (" --quick" if args.quick else "") + (
        f" --frames {args.frames}" if args.frames else "") + (
        f" --scenes {args.scenes}" if args.scenes != "enter" else "")
    meta = dict(cmd=cmd, n=n, quick=args.quick, commit=commit, cores=os.cpu_count(), load0=load0[0], load1=load1[0],
                seconds=time.time() - t0)
    with open(os.path.join(args.out, stem + ".json"), "w") as fh:
        json.dump(dict(rows=rows, meta=meta, log=logs), fh, indent=1)
    write_outputs(rows, meta, args.out, stem)
    log(f"wrote {os.path.join(os.path.relpath(args.out, ROOT), stem)}.md / .png / .json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
