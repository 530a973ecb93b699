"""Where the time goes, measured on the code users run: `jaxwarp.Corrector`, `Corrector.run` and the
`jaxwarp correct` command line, every time beside SciPy's LSMR on the paper's energy in the same run.

    python -m bench.jit                  # everything (~25 min on 2 quiet cores)
    python -m bench.jit --quick          # 640x480 only, short clips, small N (~5 min)
    python -m bench.jit --minute         # adds the 1-minute 1080p clip through the CLI (~+6 min)

1. Reference: SciPy's LSMR (column-scaled, the loosest tolerance within 0.01 px of a float64
   optimum) on the paper preset's energy in the paper's own similarity variables, the full volume
   of `bench.solve`'s problem (run as `python -m bench.solve`, in a process of its own because it
   enables float64). Every time below is also given as this reference's ms per frame over ours.
2. Solve + render with true inputs (faces, masks and lines of `jaxwarp.synthetic.make_scene`, 3
   heads, 640x480 unless `--sizes` says otherwise): `Corrector.push` / `finish` in full,
   sequential K = 8 (strides 1, 2, 4) and window P = K = 4, each video run twice on one Corrector
   (`reset` between; the second run is timed: compiled code is warm, as in a batch worker or a
   second clip). The Corrector's own stage clock (`CorrectorStats.seconds`) splits frame data,
   solve and render.
3. End to end, unaided, in memory: `Corrector.run` over the frames with perception on (CenterFace,
   selfie segmentation, lines), serial (`staged=False`) against staged (threads for drawing
   frames, perception and the solve), with the per-stage seconds.
4. The command line: `python -m jaxwarp correct IN OUT --fov F --timings` on an mp4 with audio
   (decode and encode included), each size twice in fresh processes (the second finds the
   compiled solve on disk); wall time includes the process start. `--minute`: a 60 s 1080p clip.
5. Scaling in N: full mode on `bench._problems` problems at 640x480 (default preset), through
   `MeshSolver` (the blocks and sweeps full mode runs on long clips), each N in a fresh process:
   ms per frame, peak RSS, CG iterations.
6. Recompiles: a second, third... video of another length or face count, counted with
   `jax_log_compiles`.

Writes bench/results/jit.md and jit.json (`--quick`: jit_quick.*); bench/RESULTS.md is written by
hand from them. Give the load with every number: the script records `os.getloadavg()`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

from bench._common import ROOT, cpu_model, git_commit

RESULTS = os.path.join(ROOT, "bench", "results")
FOV = 105.0


def _load() -> float:
    return os.getloadavg()[0]


def _py(args: list[str], timeout: float = 3600, env: dict | None = None
        ) -> tuple[str, str, float]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=ROOT,
                         timeout=timeout, env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed ({out.returncode}):\n{out.stderr[-2000:]}")
    return out.stdout, out.stderr, wall


# ------------------------------------------------------------------------------------------------
# 1. the reference
# ------------------------------------------------------------------------------------------------


def lsmr_reference(n: int) -> dict:
    """LSMR's ms per frame on the paper's energy (paper's variables), from bench.solve's table."""
    text, _, _ = _py(["-m", "bench.solve", "--presets", "paper", "--sizes", str(n), "--repeats", "1"])
    rows = [ln for ln in text.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in rows[0].strip("|").split("|")]
    vals = [c.strip() for c in rows[2].strip("|").split("|")]
    col = head.index("LSMR scaled, paper's variables, ms/frame")
    ours = head.index("solve ms/frame (median)")
    return dict(n=n, lsmr_ms=float(vals[col]), ours_paper_ms=float(vals[ours]),
                problem="1024x768, 2 faces 260 px, wall lines, paper preset 33x25 (bench.solve)")


# ------------------------------------------------------------------------------------------------
# 2. solve + render, true inputs
# ------------------------------------------------------------------------------------------------

MODES = (("full", dict(mode="full")),
         ("sequential K=8", dict(mode="sequential", lookahead=8)),
         ("sequential K=8 stride 2", dict(mode="sequential", lookahead=8, stride=2)),
         ("sequential K=8 stride 4", dict(mode="sequential", lookahead=8, stride=4)),
         ("window P=K=4", dict(mode="window", past=4, lookahead=4)),
         ("window P=K=8", dict(mode="window", past=8, lookahead=8)))


def _scene(width, height, n, seed=1):
    from jaxwarp.synthetic import make_scene

    return make_scene(width, height, n, fov=FOV, heads=3, seed=seed)


def _push_all(c, scene, true_inputs: bool) -> float:
    t0 = time.perf_counter()
    n = len(scene.frames)
    for t in range(n):
        f = scene.focal if scene.focal is not None and not hasattr(scene.focal, "__len__") \
            else float(scene.focal[t])
        kw = dict(faces=scene.faces[t], mask=scene.masks[t], lines=scene.lines[t]) \
            if true_inputs else {}
        c.push(scene.frames[t], f, **kw)
    for _ in c.finish():
        pass
    return time.perf_counter() - t0


def solve_render(width, height, n, log) -> list[dict]:
    import jaxwarp

    scene = _scene(width, height, n)
    rows = []
    for name, kw in MODES:
        c = jaxwarp.Corrector(n_frames=n, **kw)
        _push_all(c, scene, True)  # compiles
        c.reset(n)
        wall = _push_all(c, scene, True)
        s = c.stats.seconds
        ms = {k: 1e3 * s.get(k, 0.0) / n for k in ("frame data", "solve", "render")}
        row = dict(size=f"{width}x{height}", mode=name, n=n, wall_ms=1e3 * wall / n,
                   solve_render_ms=ms["solve"] + ms["render"], **{k + "_ms": v for k, v in ms.items()},
                   iterations=c.stats.iterations, solves=c.stats.solves, load=_load())
        log(f"solve+render {row['size']} {name:24s}: {row['solve_render_ms']:.1f} ms/frame "
            f"(solve {ms['solve']:.1f}, render {ms['render']:.1f}, frame data "
            f"{ms['frame data']:.1f}; push loop {row['wall_ms']:.1f}) load {row['load']:.1f}")
        rows.append(row)
    return rows


# ------------------------------------------------------------------------------------------------
# 3. end to end in memory: serial against staged
# ------------------------------------------------------------------------------------------------


def staged_vs_serial(width, height, n, log) -> list[dict]:
    import contextlib

    import jaxwarp

    scene = _scene(width, height, n, seed=2)
    f = float(scene.focal if not hasattr(scene.focal, "__len__") else scene.focal[0])
    rows = []
    c = jaxwarp.Corrector()
    for staged in (False, True, False, True):  # the first pair warms up models and compiles
        c.reset(n)
        t0 = time.perf_counter()
        with contextlib.closing(c.run(((fr, f) for fr in scene.frames), staged=staged,
                                      threads=1 if staged else None)) as recs:
            count = sum(1 for _ in recs)
        wall = time.perf_counter() - t0
        assert count == n
        rows.append(dict(size=f"{width}x{height}", staged=staged, n=n, ms=1e3 * wall / n,
                         seconds={k: 1e3 * v / n for k, v in c.stats.seconds.items()},
                         load=_load()))
    rows = rows[2:]
    for r in rows:
        log(f"end to end {r['size']} {'staged' if r['staged'] else 'serial':6s}: {r['ms']:.1f} "
            f"ms/frame ({1e3 / r['ms']:.1f} fps) " + ", ".join(f"{k} {v:.1f}" for k, v in
                                                              r["seconds"].items())
            + f"; load {r['load']:.1f}")
    return rows


# ------------------------------------------------------------------------------------------------
# 4. the command line
# ------------------------------------------------------------------------------------------------

_TIMINGS = re.compile(r"stages, ms per frame: (.*); ([\d.]+) ms per frame in all")


def _clip(path, width, height, n, seconds=None):
    from jaxwarp.testing import tone_clip

    scene = _scene(width, height, n, seed=3)
    frames = scene.frames
    total = n if seconds is None else int(round(seconds * 24))

    def pingpong():
        period = 2 * n - 2
        for i in range(total):
            j = i % period
            yield frames[j if j < n else period - j]

    tone_clip(path, pingpong(), width=width, height=height, fps=24, audio_rate=48000,
              preset="veryfast")
    return total


def cli(width, height, n, log, *, seconds=None, runs=2, cache=None) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as d:
        src = os.path.join(d, "in.mp4")
        total = _clip(src, width, height, n, seconds)
        for run in range(runs):
            _, out, wall = _py(["-m", "jaxwarp", "correct", src, os.path.join(d, "out.mp4"),
                             "--fov", str(FOV), "--timings", "-q"],
                            env={"JAXWARP_CACHE_DIR": cache} if cache else None)
            m = _TIMINGS.search(out)
            row = dict(size=f"{width}x{height}", frames=total, run=run + 1, wall_s=wall,
                       wall_fps=total / wall, pipeline_ms=float(m.group(2)) if m else None,
                       stages=m.group(1) if m else out[-500:], load=_load())
            log(f"cli {row['size']} {total} frames run {run + 1}: {wall:.1f} s wall "
                f"({row['wall_fps']:.1f} fps incl. start-up); pipeline {row['pipeline_ms']} ms/frame;"
                f" {row['stages']}; load {row['load']:.1f}")
            rows.append(row)
    return rows


# ------------------------------------------------------------------------------------------------
# 5. scaling in N
# ------------------------------------------------------------------------------------------------

CHILD = r"""
import json, resource, sys, time
import jaxwarp
from jaxwarp.solve import MeshSolver
from bench._problems import problem
a = json.loads(sys.argv[1])
cfg, data = problem(a["n"], "default", height=480, width=640, face_size=150.0)
def run():
    s = MeshSolver(cfg, mode=a["mode"], past=a["past"], lookahead=a["lookahead"], n_frames=a["n"])
    t0 = time.perf_counter()
    out = []
    for fd in data:
        out += s.push(fd)
    out += list(s.finish())
    return time.perf_counter() - t0, s.stats
run()
dt, st = run()
with open("/proc/self/status") as f:
    hwm = [int(l.split()[1]) for l in f if l.startswith("VmHWM")][0] / 1024
print(json.dumps(dict(ms=1e3 * dt / a["n"], rss_mb=hwm, solves=st.solves,
                      iterations=st.iterations_per_solve)))
"""


def scaling(points, log) -> list[dict]:
    rows = []
    for mode, n, past, k in points:
        out, _, _ = _py(["-c", CHILD, json.dumps(dict(mode=mode, n=n, past=past, lookahead=k))])
        r = json.loads(out.strip().splitlines()[-1])
        r.update(mode=mode if mode == "full" else f"{mode} P={past} K={k}", n=n, load=_load())
        log(f"scaling {r['mode']:20s} N={n:5d}: {r['ms']:.2f} ms/frame, peak RSS {r['rss_mb']:.0f} "
            f"MB, {r['solves']} solves, {r['iterations']:.0f} CG its per solve; load {r['load']:.1f}")
        rows.append(r)
    return rows


# ------------------------------------------------------------------------------------------------
# 6. recompiles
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
        self._lg = logging.getLogger("jax")
        self._lg.addHandler(self.handler)
        self._lg.setLevel(logging.DEBUG)
        for h in logging.getLogger().handlers + [logging.lastResort]:
            if h is not None:
                h.setLevel(logging.ERROR)

    def close(self):
        import jax

        self._lg.removeHandler(self.handler)
        jax.config.update("jax_log_compiles", False)


def recompiles(log, quick) -> list[dict]:
    import jaxwarp
    from bench._problems import face_boxes, wall_lines
    from jaxwarp.projection import focal_from_fov
    from jaxwarp.solve import MeshSolver

    H, W = 480, 640
    cfg = jaxwarp.make_config("default", height=H, width=W, rows=13, cols=17)  # shapes only
    focal = focal_from_fov(100.0, H, W)

    def video(n, heads, seed):
        faces = face_boxes(n, H, W, 80.0, heads=heads, seed=seed)
        lines = wall_lines(faces, H, W)
        return [jaxwarp.frame_data(cfg, focal, faces[t], None, lines[t]) for t in range(n)]

    videos = [("A", 60, 2), ("B: another length", 75, 2), ("C: 3 faces", 60, 3),
              ("D: 1 face", 60, 1), ("E: another length", 200, 2)]
    if quick:
        videos = videos[:3]
    rows, cc = [], CompileCounter()
    try:
        for mode in ("full", "window", "sequential"):
            for name, n, heads in videos:
                data = video(n, heads, seed=len(name))
                c0 = len(cc.names)
                s = MeshSolver(cfg, mode=mode, past=4, lookahead=8, n_frames=n)
                for fd in data:
                    s.push(fd)
                list(s.finish())
                new = cc.names[c0:]
                rows.append(dict(mode=mode, video=name, frames=n, faces=heads, compiles=len(new),
                                 functions=sorted(set(new))))
                log(f"recompiles {mode:10s} {name:18s} N={n:3d} faces={heads}: {len(new)} XLA "
                    f"compiles {sorted(set(new))}")
    finally:
        cc.close()
    return rows


# ------------------------------------------------------------------------------------------------
# report
# ------------------------------------------------------------------------------------------------


def _ratio(ref, ms):
    return f"{ref / ms:.1f}x" if ms else "–"


def write_md(res, path, cmd):
    ref = res["reference"]["lsmr_ms"]
    L = [f"# Where the time goes ({'quick' if res['quick'] else 'full'} run)", "",
         f"`{cmd}` at commit {res['commit']} on {res['machine']}; JAX backend {res['backend']}; "
         f"load average {res['load_start']:.1f} at the start and {res['load_end']:.1f} at the end.",
         "", "## Reference", "",
         f"SciPy LSMR on the paper's energy in the paper's variables: **{ref:.1f} ms per frame** "
         f"(N = {res['reference']['n']}, {res['reference']['problem']}); our solve on the same "
         f"problem {res['reference']['ours_paper_ms']:.2f} ms per frame. 'vs LSMR' below = LSMR's "
         "ms per frame / ours (higher is better).", "",
         "## Solve + render, true inputs (`Corrector.push`, second video)", "",
         "| size | mode | solve + render ms/frame | vs LSMR | solve | render | frame data | "
         "push loop | CG its | load |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["solve_render"]:
        its = "–" if r["iterations"] is None else f"{r['iterations'] / max(r['solves'], 1):.0f}"
        L.append(f"| {r['size']} | {r['mode']} | **{r['solve_render_ms']:.1f}** | "
                 f"{_ratio(ref, r['solve_render_ms'])} | {r['solve_ms']:.1f} | {r['render_ms']:.1f}"
                 f" | {r['frame data_ms']:.1f} | {r['wall_ms']:.1f} | {its} | {r['load']:.1f} |")
    L += ["", "## End to end unaided, in memory (`Corrector.run`, full mode, perception on)", "",
          "| size | run | ms/frame | fps | vs LSMR | stages (ms/frame) | load |",
          "|---|---|---|---|---|---|---|"]
    for r in res["end_to_end"]:
        st = ", ".join(f"{k} {v:.1f}" for k, v in r["seconds"].items())
        L.append(f"| {r['size']} | {'staged' if r['staged'] else 'serial'} | **{r['ms']:.1f}** | "
                 f"{1e3 / r['ms']:.1f} | {_ratio(ref, r['ms'])} | {st} | {r['load']:.1f} |")
    L += ["", "## The command line (`jaxwarp correct IN OUT --fov 105 --timings`; decode and "
          "encode included)", "",
          "| size | frames | run | wall s | wall fps (with start-up) | pipeline ms/frame | "
          "stages | load |", "|---|---|---|---|---|---|---|---|"]
    for r in res["cli"]:
        L.append(f"| {r['size']} | {r['frames']} | {r['run']} | {r['wall_s']:.1f} | "
                 f"**{r['wall_fps']:.1f}** | {r['pipeline_ms']} | {r['stages']} | {r['load']:.1f} |")
    L += ["", "## Scaling in N (`MeshSolver`, 640x480, default preset, second run in the process)",
          "", "| mode | N | ms/frame | vs LSMR | peak RSS MB | solves | CG its/solve | load |",
          "|---|---|---|---|---|---|---|---|"]
    for r in res["scaling"]:
        L.append(f"| {r['mode']} | {r['n']} | {r['ms']:.2f} | {_ratio(ref, r['ms'])} | "
                 f"{r['rss_mb']:.0f} | {r['solves']} | {r['iterations']:.0f} | {r['load']:.1f} |")
    L += ["", "## Recompiles (13 x 17 mesh: only shapes matter)", "",
          "| mode | video | N | faces | XLA compiles | functions |", "|---|---|---|---|---|---|"]
    for r in res["recompiles"]:
        L.append(f"| {r['mode']} | {r['video']} | {r['frames']} | {r['faces']} | {r['compiles']} |"
                 f" {', '.join(r['functions'])} |")
    with open(path, "w") as f:
        f.write("\n".join(L) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--minute", action="store_true", help="add a 60 s 1080p clip through the CLI")
    ap.add_argument("--frames", type=int, default=None, help="frames per clip (48; quick 24)")
    ap.add_argument("--only", nargs="*", default=None,
                    choices=["reference", "solve_render", "end_to_end", "cli", "scaling",
                             "recompiles"])
    args = ap.parse_args(argv)
    import jax

    n = args.frames or (24 if args.quick else 48)
    sizes = [(640, 480)] if args.quick else [(640, 480), (1024, 768), (1920, 1080)]
    want = set(args.only or ["reference", "solve_render", "end_to_end", "cli", "scaling",
                             "recompiles"])
    res = dict(quick=args.quick, commit=git_commit(), load_start=_load(),
               machine=f"{platform.machine()}, {cpu_model()}, {os.cpu_count()} cores",
               backend=jax.default_backend(), reference=dict(lsmr_ms=float("nan"), n=0,
                                                             ours_paper_ms=float("nan"),
                                                             problem="not run"),
               solve_render=[], end_to_end=[], cli=[], scaling=[], recompiles=[])

    def log(msg):
        print(msg, flush=True)

    if "reference" in want:
        res["reference"] = lsmr_reference(30 if args.quick else 100)
        log(f"reference: LSMR {res['reference']['lsmr_ms']:.1f} ms/frame; load {_load():.1f}")
    if "solve_render" in want:
        res["solve_render"] = solve_render(640, 480, n, log)
    if "end_to_end" in want:
        for w, h in sizes:
            res["end_to_end"] += staged_vs_serial(w, h, n, log)
    if "cli" in want:
        with tempfile.TemporaryDirectory() as cache:
            for w, h in sizes:
                res["cli"] += cli(w, h, n, log, cache=cache)
            if args.minute:
                res["cli"] += cli(1920, 1080, n, log, seconds=60, runs=1, cache=cache)
    if "scaling" in want:
        pts = [("full", m, 0, 0) for m in ((32, 128) if args.quick else (32, 128, 512, 1000))]
        pts += [("sequential", 128, 0, 8), ("window", 128, 4, 4)]
        res["scaling"] = scaling(pts, log)
    if "recompiles" in want:
        res["recompiles"] = recompiles(log, args.quick)
    res["load_end"] = _load()
    stem = "jit_quick" if args.quick else "jit"
    with open(os.path.join(RESULTS, stem + ".json"), "w") as f:
        json.dump(res, f, indent=1)
    cmd = "python -m bench.jit " + " ".join(sys.argv[1:] if argv is None else argv)
    write_md(res, os.path.join(RESULTS, stem + ".md"), cmd.strip())
    log(f"wrote bench/results/{stem}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
