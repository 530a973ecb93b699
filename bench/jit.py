"""Where the time goes: compile time and steady-state ms per frame of every stage, scaling in N,
and recompiles.

    python -m bench.jit                    # all of it (~20 min on 2 cores at load 5)
    python -m bench.jit --quick            # 640x480 only, short clips, small N (< 3 min)
    python -m bench.jit --device gpu       # the same on a GPU through JAX (falls back to the CPU)

1. Stages, at 640x480, 1024x768 and 1920x1080, on a rendered synthetic clip
   (`jaxwarp.synthetic.make_scene`, 3 heads) with the settings the CLI uses by default (`jaxwarp
   correct IN OUT`: preset default, mode full, x264 preset medium, crf 18): face detection, face
   tracking, segmentation, lines (`jaxwarp.perception.Perception`'s own per-stage timings; the
   detector runs on key frames only, its cost is spread over all frames), energy assembly
   (`frame_data` per frame + `stack_block` of the whole clip / N), the solve (`solve_block` of the
   whole clip: compile = `lower().compile()`, steady = the compiled call / N), rendering
   (`render_frame`), decode and encode (`jaxwarp.video`). "First call" is the compile time for the
   solve and the first-call overhead (session creation, first run) for the others. Steady state is
   the median over `--repeats` runs of the mean ms per frame, with the spread (min - max).
   End to end = the sum of the stages without decode and encode; it is checked against a direct
   timing of `jaxwarp.correct_video` on the same clip (second call).
2. Profile of the solve at each size: PCG iterations, and the cost of one normal-operator product
   and one preconditioner application (jitted on their own).
3. Scaling: solve time and peak RSS against N for full and window (P = K = 8, the CLI's), each
   point in its own process (peak RSS: the kernel's VmHWM of that process), on `bench/_problems.py` problems
   (1024x768, 2 faces, the paper preset: 33 x 25 mesh).
4. Recompiles: a second (and third, fourth) video of another length or another number of faces,
   counted with `jax_log_compiles` (every XLA compile) and `compile_count()`.

Writes bench/results/jit.md and jit.json (`--quick`: jit_quick.*); bench/RESULTS.md is written
by hand from them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
from bench._common import git_commit  # noqa: E402

RESULTS = os.path.join(ROOT, "bench", "results")


SIZES = ((640, 480), (1024, 768), (1920, 1080))
PAPER_MS = {"face tracking and segmentation": 63, "line detection and tracking": 37,
            "mesh optimization": 642, "image warping": 99, "total": 841}


def _set_device(device: str) -> str:
    """Pick the JAX platform before jax is imported; returns what was asked for."""
    if device == "cpu":
        os.environ["JAX_PLATFORMS"] = "cpu"
    elif device == "gpu":
        os.environ.setdefault("JAX_PLATFORMS", "cuda,cpu")
    return device


def _stats(values):
    v = sorted(values)
    return {"median": statistics.median(v), "min": v[0], "max": v[-1], "n": len(v)}


def _fmt(s):
    return f"{s['median']:.1f} ({s['min']:.1f}–{s['max']:.1f})"


# ------------------------------------------------------------------------------------------------
# 1 + 2: stages and solve profile
# ------------------------------------------------------------------------------------------------


def bench_size(width, height, n, repeats, log):
    import jax
    import numpy as np

    import jaxwarp
    from jaxwarp import video as V
    from jaxwarp.energy import rows_bucket, stack_block
    from jaxwarp.energy import bucket as f_bucket
    from jaxwarp.perception import Perception
    from jaxwarp.render import render_frame
    from jaxwarp.solve._core import _make_data, held_after, identity_start, lower_solve_block
    from jaxwarp.solve import SlotAssigner, time_bucket
    from jaxwarp.solve._normal import face_window, normal_mv
    from jaxwarp.synthetic import make_scene

    out = {"size": f"{width}x{height}", "frames": n}
    t = time.perf_counter()
    sc = make_scene(width, height, n, heads=3, seed=3)
    log(f"{width}x{height}: rendered {n} frames in {time.perf_counter() - t:.1f} s")
    frames = sc.frames
    cfg = jaxwarp.make_config("default", height=height, width=width)
    out["mesh"] = f"{cfg.cols}x{cfg.rows}"
    stages = {}

    # perception: first call (sessions + first frame), then repeats of the whole clip
    t = time.perf_counter()
    p = Perception()
    p.process(frames[0])
    first_perc = (time.perf_counter() - t) * 1e3
    per = {k: [] for k in ("face_detection", "face_tracking", "segmentation", "lines")}
    obs = None
    for _ in range(repeats):
        p.reset()
        acc = {k: 0.0 for k in per}
        obs = []
        for f in frames:
            o = p.process(f)
            obs.append(o)
            for k in per:
                acc[k] += p.timings[k]
        for k in per:
            per[k].append(acc[k] / n)
    names = {"face_detection": "detection", "face_tracking": "tracking",
             "segmentation": "segmentation", "lines": "lines"}
    for k, v in per.items():
        stages[names[k]] = {"first_ms": first_perc if k == "face_detection" else None, **_stats(v)}
    faces = [o.faces for o in obs]
    masks = [o.mask for o in obs]
    lines = [o.lines for o in obs]

    # energy assembly: frame_data per frame + stack_block of the clip
    focal = float(sc.focal_at(0))
    ts = []
    data = None
    for _ in range(repeats):
        t = time.perf_counter()
        data = [jaxwarp.frame_data(cfg, focal, faces[i], masks[i], lines[i]) for i in range(n)]
        ts.append((time.perf_counter() - t) * 1e3 / n)
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in data]
    T = time_bucket(n)
    F = f_bucket(max([max(s.values(), default=-1) + 1 for s in slots] + [0]), 2)
    K = rows_bucket(data)
    tb = []
    block = None
    for _ in range(repeats):
        t = time.perf_counter()
        block = stack_block(cfg, data, slots, T, F, K, temporal=True, lines=True)
        jax.block_until_ready(block)
        tb.append((time.perf_counter() - t) * 1e3 / n)
    stages["energy assembly"] = {"first_ms": None, **_stats([a + b for a, b in zip(ts, tb)]),
                                 "frame_data_ms": statistics.median(ts),
                                 "stack_block_ms": statistics.median(tb)}
    out["block"] = {"T": T, "F": F, "K": K}

    # solve: AOT compile, then the compiled call
    y0 = identity_start(block)
    t = time.perf_counter()
    compiled = lower_solve_block(block, y0, cfg).compile()
    compile_ms = (time.perf_counter() - t) * 1e3
    tsol = []
    sol = None
    for _ in range(repeats):
        t = time.perf_counter()
        sol = jax.block_until_ready(compiled(block, y0, held_after(block, cfg)))
        tsol.append((time.perf_counter() - t) * 1e3 / n)
    stages["solve"] = {"first_ms": compile_ms, **_stats(tsol)}
    meshes = np.asarray(sol.X, np.float64)[:n] + np.asarray(block.grid, np.float64)

    # profile: PCG iterations (reported by the solve itself) and one H x, M^-1 x
    steps = [int(sol.iterations)]  # all Gauss-Newton steps' CG steps together
    d = _make_data(block, cfg, face_window(block))
    mv = jax.jit(lambda y, d: normal_mv(y, d.block, cfg, d.rel, d.sten))
    pc = jax.jit(lambda y, d: d.precond(y))
    y = (sol.X, sol.theta)
    jax.block_until_ready(mv(y, d))
    jax.block_until_ready(pc(y, d))
    reps = max(5, repeats)
    t_mv, t_pc = [], []
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(mv(y, d))
        t_mv.append((time.perf_counter() - t) * 1e3)
        t = time.perf_counter()
        jax.block_until_ready(pc(y, d))
        t_pc.append((time.perf_counter() - t) * 1e3)
    iters = sum(steps)
    out["profile"] = {
        "pcg_steps_per_gn_step": steps, "pcg_iterations": iters,
        "matvec_ms": statistics.median(t_mv), "precond_ms": statistics.median(t_pc),
        "iterations_ms_per_frame": iters * (statistics.median(t_mv) + statistics.median(t_pc)) / n,
    }

    # rendering
    render_frame(frames[0], meshes[0])
    tr = []
    for _ in range(repeats):
        t = time.perf_counter()
        for i in range(n):
            render_frame(frames[i], meshes[i])
        tr.append((time.perf_counter() - t) * 1e3 / n)
    stages["rendering"] = {"first_ms": None, **_stats(tr)}

    # encode (the CLI's defaults: libx264, crf 18, preset medium) and decode
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "clip.mp4")
        te, td = [], []
        first_enc = first_dec = None
        for r in range(repeats):
            t = time.perf_counter()
            w = V.VideoWriter(path, width, height, fps=30, crf=18, preset="medium")
            for i in range(n):
                w.write(frames[i])
                if first_enc is None and i == 0:
                    first_enc = (time.perf_counter() - t) * 1e3
            w.close()
            te.append((time.perf_counter() - t) * 1e3 / n)
            t = time.perf_counter()
            k = 0
            with V.VideoReader(path) as rd:
                for _ in rd:
                    if first_dec is None:
                        first_dec = (time.perf_counter() - t) * 1e3
                    k += 1
            td.append((time.perf_counter() - t) * 1e3 / max(k, 1))
        stages["video decode"] = {"first_ms": first_dec, **_stats(td)}
        stages["video encode"] = {"first_ms": first_enc, **_stats(te)}
    out["stages"] = stages
    core = ("detection", "tracking", "segmentation", "lines", "energy assembly", "solve", "rendering")
    out["end_to_end_ms"] = sum(stages[s]["median"] for s in core)

    # direct: correct_video on the same clip (CLI defaults), second call
    jaxwarp.correct_video(frames, focal)
    t = time.perf_counter()
    jaxwarp.correct_video(frames, focal)
    out["correct_video_ms"] = (time.perf_counter() - t) * 1e3 / n
    log(f"{width}x{height}: mesh {out['mesh']}, block {out['block']}; " + ", ".join(
        f"{k} {v['median']:.1f}" for k, v in stages.items()) +
        f" ms/frame; end to end {out['end_to_end_ms']:.0f} ms/frame (correct_video "
        f"{out['correct_video_ms']:.0f}); solve compile {compile_ms / 1e3:.1f} s, "
        f"{iters} PCG iterations, H x {out['profile']['matvec_ms']:.1f} ms, M^-1 x "
        f"{out['profile']['precond_ms']:.1f} ms  [load {os.getloadavg()[0]:.1f}]")
    return out


# ------------------------------------------------------------------------------------------------
# 3: scaling in N (one child process per point)
# ------------------------------------------------------------------------------------------------


CHILD = r"""
import json, os, resource, sys, time
import jax, numpy as np
from bench._problems import problem
from jaxwarp.solve import MeshSolver
from jaxwarp.solve._core import held_after, identity_start, lower_solve_block, solve_block
from jaxwarp.solve import SlotAssigner, time_bucket
from jaxwarp.energy import bucket, rows_bucket, stack_block
mode, n = {mode!r}, {n}
cfg, data = problem(n)
def hwm():  # this process's own peak RSS, MB (ru_maxrss would carry the parent's over exec)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
rss0 = hwm()
if mode == "full":
    a = SlotAssigner(); slots = [a.assign(fd.face_ids.tolist()) for fd in data]
    T = time_bucket(n); F = bucket(max(max(s.values(), default=-1) + 1 for s in slots), 2)
    K = rows_bucket(data)
    t = time.perf_counter()
    block = stack_block(cfg, data, slots, T, F, K)
    y0 = identity_start(block)
    c = lower_solve_block(block, y0, cfg).compile()
    compile_s = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(c(block, y0, held_after(block, cfg)))
    solve_s = time.perf_counter() - t
else:
    st = MeshSolver(cfg, mode="window", past=8, lookahead=8)
    times = []
    for fd in data:
        t = time.perf_counter(); out = st.push(fd); dt = time.perf_counter() - t
        times += [dt / max(len(out), 1)] * len(out)
    t = time.perf_counter(); out = list(st.finish()); dt = time.perf_counter() - t
    times += [dt / max(len(out), 1)] * len(out)
    compile_s = times[0] - float(np.median(times[1:]))
    solve_s = sum(times) - compile_s
rss = hwm()
print("RESULT" + json.dumps(dict(mode=mode, n=n, compile_s=compile_s, solve_s=solve_s,
      ms_per_frame=1e3 * solve_s / n, peak_rss_mb=rss, rss_before_solve_mb=rss0,
      mesh=f"{{cfg.cols}}x{{cfg.rows}}")))
"""


def scaling(ns_full, ns_window, log):
    rows = []
    for mode, ns in (("full", ns_full), ("window", ns_window)):
        for n in ns:
            code = CHILD.format(mode=mode, n=n)
            t = time.perf_counter()
            r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                               env=dict(os.environ))
            res = [l for l in r.stdout.splitlines() if l.startswith("RESULT")]
            if r.returncode or not res:
                log(f"scaling {mode} N={n} failed: {r.stderr[-600:]}")
                continue
            row = json.loads(res[0][6:])
            rows.append(row)
            log(f"scaling {mode:6s} N={n:5d}: solve {row['solve_s']:.1f} s ({row['ms_per_frame']:.0f} "
                f"ms/frame), compile {row['compile_s']:.1f} s, peak RSS {row['peak_rss_mb']:.0f} MB "
                f"({row['rss_before_solve_mb']:.0f} before the solve)  [{time.perf_counter() - t:.0f} s, "
                f"load {os.getloadavg()[0]:.1f}]")
    return rows


def linear_fit(rows, mode, key):
    import numpy as np

    r = [x for x in rows if x["mode"] == mode]
    if len(r) < 2:
        return None
    n = np.array([x["n"] for x in r], float)
    y = np.array([x[key] for x in r], float)
    a, b = np.polyfit(n, y, 1)
    pred = a * n + b
    r2 = 1 - np.sum((y - pred) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-12)
    return {"slope": float(a), "intercept": float(b), "r2": float(r2)}


# ------------------------------------------------------------------------------------------------
# 4: recompiles
# ------------------------------------------------------------------------------------------------


class CompileCounter:
    """Counts XLA compiles from `jax_log_compiles` records (and which functions they were)."""

    def __init__(self):
        import logging

        import jax

        jax.config.update("jax_log_compiles", True)
        self.names: list[str] = []
        counter = self

        class H(logging.Handler):
            def emit(self, record):
                msg = record.getMessage()
                if msg.startswith("Compiling "):
                    counter.names.append(msg.split()[1])

        self.handler = H(level=logging.DEBUG)
        lg = logging.getLogger("jax")
        lg.addHandler(self.handler)
        lg.setLevel(logging.DEBUG)
        for h in logging.getLogger().handlers + [logging.lastResort]:
            if h is not None:
                h.setLevel(logging.ERROR)  # keep the records out of the console
        self._lg = lg

    def close(self):
        import jax

        self._lg.removeHandler(self.handler)
        jax.config.update("jax_log_compiles", False)


def recompiles(log, quick):

    import jaxwarp
    from bench._problems import face_boxes, wall_lines
    from jaxwarp.projection import focal_from_fov
    from jaxwarp.solve import solve_meshes
    from jaxwarp.solve._core import compile_count

    # speed does not matter here, only shapes: a small mesh
    H, W = 480, 640
    cfg = jaxwarp.make_config("default", height=H, width=W, rows=13, cols=17)
    focal = focal_from_fov(100.0, H, W)

    def video(n, heads, seed):
        faces = face_boxes(n, H, W, 80.0, heads=heads, seed=seed)
        lines = wall_lines(faces, H, W)
        return [jaxwarp.frame_data(cfg, focal, faces[t], None, lines[t]) for t in range(n)]

    videos = [("A", 60, 2), ("B: another length", 75, 2), ("C: 3 faces", 60, 3),
              ("D: 1 face", 60, 1), ("E: another length", 200, 2)]
    if quick:
        videos = videos[:3]
    rows = []
    cc = CompileCounter()
    try:
        for mode in ("full", "window", "sequential"):
            for name, n, heads in videos:
                data = video(n, heads, seed=len(name))
                c0, k0 = len(cc.names), compile_count()
                solve_meshes(cfg, data, mode=mode, past=8, lookahead=8)
                new = cc.names[c0:]
                rows.append(dict(mode=mode, video=name, frames=n, faces=heads, compiles=len(new),
                                 solve_block_compiles=compile_count() - k0,
                                 functions=sorted(set(new))))
                log(f"recompiles {mode:10s} video {name:18s} N={n:3d} faces={heads}: {len(new)} XLA "
                    f"compiles ({compile_count() - k0} of solve_block) {sorted(set(new))}")
    finally:
        cc.close()
    return rows


# ------------------------------------------------------------------------------------------------
# report
# ------------------------------------------------------------------------------------------------


def write_md(res, path, cmd):
    L = [f"# jit harness ({'quick' if res['quick'] else 'full'} run)", "",
         f"`{cmd}` at commit {res.get('commit', 'unknown')} on {res['machine']}; JAX backend `{res['backend']}` ({res['devices']}); "
         f"load average {res['load_start']:.1f} at start, {res['load_end']:.1f} at the end "
         f"(the cores are shared: timings are inflated).", ""]
    L += ["## Stages (ms per frame; median over repeats, (min–max); first call = compile for the "
          "solve)", ""]
    sizes = res["sizes"]
    hdr = "| stage | " + " | ".join(f"{s['size']} first call (ms) | {s['size']} steady" for s in sizes) + " |"
    L += [hdr, "|" + "---|" * (1 + 2 * len(sizes))]
    for st in sizes[0]["stages"]:
        cells = []
        for s in sizes:
            v = s["stages"][st]
            cells += ["–" if v["first_ms"] is None else f"{v['first_ms']:.0f}", _fmt(v)]
        L.append(f"| {st} | " + " | ".join(cells) + " |")
    L.append("| **end to end** (sum, no decode/encode) | " + " | ".join(
        f" | **{s['end_to_end_ms']:.0f}** ({1e3 / s['end_to_end_ms']:.1f} fps)" for s in sizes) + " |")
    L.append("| correct_video (direct, 2nd call) | " + " | ".join(
        f" | {s['correct_video_ms']:.0f}" for s in sizes) + " |")
    L += ["", "Mesh and block per size: " + "; ".join(
        f"{s['size']}: mesh {s['mesh']} (cols x rows), full-mode block T={s['block']['T']} frames "
        f"(N={s['frames']}), F={s['block']['F']} face slots, K={s['block']['K']} line rows per quad"
        for s in sizes) + ".", ""]
    L += ["## Solve profile", "", "| size | PCG iterations (per Gauss-Newton step) | H x (ms) | "
          "M^-1 x (ms) | iterations x (H x + M^-1 x) / N (ms/frame) | solve (ms/frame) |",
          "|---|---|---|---|---|---|"]
    for s in sizes:
        p = s["profile"]
        L.append(f"| {s['size']} | {p['pcg_iterations']} ({', '.join(map(str, p['pcg_steps_per_gn_step']))}) | "
                 f"{p['matvec_ms']:.1f} | {p['precond_ms']:.1f} | {p['iterations_ms_per_frame']:.0f} | "
                 f"{s['stages']['solve']['median']:.0f} |")
    L += ["", "## Scaling in N (1024x768, paper preset 33 x 25 mesh, 2 faces; window P = K = 8)", "",
          "| mode | N | solve (s) | ms/frame | compile (s) | peak RSS (MB) | RSS before the solve (MB) |",
          "|---|---|---|---|---|---|---|"]
    for r in res["scaling"]:
        L.append(f"| {r['mode']} | {r['n']} | {r['solve_s']:.1f} | {r['ms_per_frame']:.0f} | "
                 f"{r['compile_s']:.1f} | {r['peak_rss_mb']:.0f} | {r['rss_before_solve_mb']:.0f} |")
    for mode in ("full", "window"):
        for key, unit in (("solve_s", "s"), ("peak_rss_mb", "MB")):
            f = res["fits"].get(f"{mode}_{key}")
            if f:
                L.append(f"\n{mode} {key}: {f['slope'] * 1000:.3g} {unit} per 1000 frames + "
                         f"{f['intercept']:.3g} {unit} (R² {f['r2']:.3f})")
    L += ["", "## Recompiles (small mesh; only shapes matter)", "",
          "| mode | video | N | faces | XLA compiles | of solve_block | functions compiled |",
          "|---|---|---|---|---|---|---|"]
    for r in res["recompiles"]:
        L.append(f"| {r['mode']} | {r['video']} | {r['frames']} | {r['faces']} | {r['compiles']} | "
                 f"{r['solve_block_compiles']} | {', '.join(r['functions'])} |")
    L += ["", "Paper (Intel W-2135, 1024x768): " + ", ".join(f"{k} {v} ms" for k, v in PAPER_MS.items()),
          ""]
    with open(path, "w") as fh:
        fh.write("\n".join(L))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--device", choices=("cpu", "gpu", "auto"), default="auto",
                    help="JAX platform: cpu, gpu (CUDA when present, else the CPU), auto (JAX's choice)")
    ap.add_argument("--sizes", default=None, help="e.g. 640x480,1024x768 (default: all three; quick: 640x480)")
    ap.add_argument("--frames", type=int, default=None, help="clip length for the stages (30; quick 12)")
    ap.add_argument("--repeats", type=int, default=None, help="repeats (3; quick 2)")
    ap.add_argument("--skip", default="", help="comma list of parts to skip: stages, scaling, recompiles")
    ap.add_argument("--update", action="store_true",
                    help="keep the parts named in --skip from the existing results file")
    ap.add_argument("--out", default=RESULTS)
    args = ap.parse_args(argv)
    _set_device(args.device)
    import jax

    import jaxwarp

    if args.device == "gpu" and jax.default_backend() == "cpu":
        print("no GPU visible to JAX: running on the CPU", flush=True)
    q = args.quick
    sizes = ([tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")] if args.sizes
             else (SIZES[:1] if q else SIZES))
    n = args.frames or (12 if q else 30)
    repeats = args.repeats or (2 if q else 3)
    skip = set(filter(None, args.skip.split(",")))
    logs = []

    def log(msg):
        print(msg, flush=True)
        logs.append(msg)

    import cv2
    import numpy as np
    import onnxruntime

    res = {"quick": q, "machine": f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores".replace("  ", " "),
           "backend": jax.default_backend(), "devices": ", ".join(str(d) for d in jax.devices()),
           "versions": {"python": platform.python_version(), "jax": jax.__version__,
                        "jaxlib": __import__("jaxlib").__version__, "numpy": np.__version__,
                        "opencv": cv2.__version__, "onnxruntime": onnxruntime.__version__,
                        "jaxwarp": jaxwarp.__version__},
           "load_start": os.getloadavg()[0], "commit": git_commit()}
    log(f"{res['machine']}, backend {res['backend']}, load {os.getloadavg()}, versions {res['versions']}")
    t0 = time.time()
    stem = "jit_quick" if q else "jit"
    old = {}
    if args.update and os.path.exists(os.path.join(args.out, stem + ".json")):
        with open(os.path.join(args.out, stem + ".json")) as fh:
            old = json.load(fh)
        logs.extend(old.get("log", []))
        res["load_start"] = min(res["load_start"], old.get("load_start", res["load_start"]))
    res["sizes"] = (old.get("sizes", []) if "stages" in skip else
                    [bench_size(w, h, n, repeats, log) for w, h in sizes])
    if "scaling" in skip:
        res["scaling"] = old.get("scaling", [])
    else:
        nf = (30, 60) if q else (30, 100, 300, 1000)
        nw = (30,) if q else (30, 100, 300, 1000)
        res["scaling"] = scaling(nf, nw, log)
    res["fits"] = {f"{m}_{k}": linear_fit(res["scaling"], m, k)
                   for m in ("full", "window") for k in ("solve_s", "peak_rss_mb")}
    res["recompiles"] = old.get("recompiles", []) if "recompiles" in skip else recompiles(log, q)
    res["load_end"] = os.getloadavg()[0]
    res["seconds"] = time.time() - t0
    log(f"done in {res['seconds']:.0f} s, load {os.getloadavg()}")
    cmd = "python -m bench.jit" + " ".join([""] + (argv if argv is not None else sys.argv[1:]))
    if old:
        cmd = old.get("cmd", "python -m bench.jit") + "`, then `" + cmd
    res["cmd"] = cmd
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, stem + ".json"), "w") as fh:
        json.dump({**res, "log": logs, "cmd": cmd}, fh, indent=1)
    if res["sizes"]:
        write_md(res, os.path.join(args.out, stem + ".md"), cmd)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
