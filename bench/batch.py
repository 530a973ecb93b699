"""`jaxwarp batch` throughput: short clips with `jaxwarp correct` once per clip in turn, 1 and 2
local workers and Ray (a local instance), as videos per minute and the scaling against one
local worker; and, with
`--segments`, how close a long video split across workers comes to one worker's meshes, and why.

Throughput: each configuration is the real command (`python -m jaxwarp batch ...` in a
subprocess, worker start-up included), after an untimed run of every clip that fills the
persistent compilation cache (once per way of running the workers: a pinned worker compiles for
its own core count), so every configuration starts its workers from a warm cache, as a user's
second batch does (`jaxwarp correct` uses the same cache). The CPU column is the whole
machine's busy time during the run (/proc/stat), so Ray's own processes count too. Rounds are
interleaved (correct, 1, 2, Ray, correct, 1, ...) so that a change in the machine's load hits
all of them; the table gives the median per configuration and `uptime`'s
load around the runs.

Segments: one worker (`jaxwarp batch CLIP`) against `--split` on 2 workers for each warm-up,
both the real command. Then, in this process and through the same worker code, what differs:
the split's perception (faces and lines per frame, against perceiving the whole video at once)
and what each difference does to the meshes (the joint solve of the split's faces with the
whole video's lines, and the other way round). The joint solve of the whole video's own
records is compared with the one-worker run too: it shows that the split's solve is exact.

    python -m bench.batch                                          # 8 clips, 48 frames, 320x240
    python -m bench.batch --clips 8 --frames 48 --size 320x240 --rounds 2 --results bench/results/batch.md
    python -m bench.batch --segments --frames 256 --split 64 --warmups 16 32 64

A warm-up shorter than the perception's window (`jaxwarp.batch._split.perception_window`) is
raised to it by the command, and here too ("24 -> 29" in the tables).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pickle
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from bench._common import ROOT, git_commit

SETTINGS = ["--fov", "103", "--x264-preset", "veryfast", "-q"]


def load() -> str:
    try:
        return "/".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:
        return "?"


def make_clips(folder: str, n: int, frames: int, width: int, height: int) -> list[str]:
    """n clips, each one face (a different LFW face) crossing part of the frame, with a tone."""
    from jaxwarp.testing import FaceMotion, lfw_face, render_clip, tone_clip, vary_face

    os.makedirs(folder, exist_ok=True)
    rng = np.random.default_rng(0)
    paths = []
    for k in range(n):
        cx, cy = rng.uniform(0.2, 0.8), rng.uniform(0.25, 0.75)
        mo = [FaceMotion(vary_face(lfw_face(k % 100), k), (cx, cy), (cx + 0.1, cy), 0.3)]
        video, _ = render_clip(height, width, mo, frames, fov_deg=103, seed=k)
        p = os.path.join(folder, f"clip{k:02d}.mp4")
        tone_clip(p, video, width=width, height=height, fps=24)
        paths.append(p)
    return paths


def machine_cpu() -> float:
    """CPU seconds the whole machine has spent busy (all processes: Ray's own included), from
    /proc/stat; NaN where there is none."""
    try:
        with open("/proc/stat") as fh:
            f = [int(v) for v in fh.readline().split()[1:]]
    except OSError:
        return float("nan")
    busy = sum(f) - f[3] - (f[4] if len(f) > 4 else 0)  # all but idle and iowait
    return busy / os.sysconf("SC_CLK_TCK")


def batch(inputs, out: str, extra: list[str], env, cores: int | None = None
          ) -> tuple[float, dict, float]:
    """Run `jaxwarp batch` in a subprocess; (wall seconds, report, the machine's busy CPU
    seconds meanwhile: every process, Ray's own included). `cores`: run it on that many of this
    process's cores only (as `taskset` would)."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "jaxwarp", "batch", *inputs, "--out-dir", out, *SETTINGS,
           *extra]
    pre = None
    if cores:
        some = sorted(os.sched_getaffinity(0))[:cores]
        pre = lambda: os.sched_setaffinity(0, some)  # noqa: E731
    c0, t0 = machine_cpu(), time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, preexec_fn=pre)
    wall, cpu = time.perf_counter() - t0, machine_cpu() - c0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    with open(os.path.join(out, "report.json")) as fh:
        return wall, json.load(fh), cpu


def correct_each(inputs, out: str, env) -> tuple[float, dict, float]:
    """`jaxwarp correct` once per clip, one after the other (what a user without batch does:
    every call starts, loads the models and the compiled solves again); like `batch`."""
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    c0, t0 = machine_cpu(), time.perf_counter()
    rows = []
    for clip in inputs:
        cmd = [sys.executable, "-m", "jaxwarp", "correct", clip,
               os.path.join(out, os.path.basename(clip)), *SETTINGS]
        t = time.perf_counter()
        p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
        rows.append({"wall_s": time.perf_counter() - t})
    return time.perf_counter() - t0, {"rows": rows}, machine_cpu() - c0


def _env(cache: str) -> dict:
    return dict(os.environ, PYTHONPATH=ROOT, JAXWARP_CACHE_DIR=cache)


def _how(c: str) -> tuple[list[str], int | None]:
    """The `jaxwarp batch` flags and the core count of a configuration ENGINE:WORKERS[:...]."""
    engine, k, *how = c.split(":")
    extra = (["--workers", k] + (["--ray"] if engine == "ray" else [])
             + (["--pin"] if "pin" in how else []))
    return extra, next((int(h[5:]) for h in how if h.startswith("cores")), None)


def throughput(args, work: str, env) -> list[str]:
    clips = make_clips(os.path.join(work, "clips"), args.clips, args.frames, *args.size)
    # Fill the cache, untimed: every clip once per way of running the workers (the clips' face
    # windows make several solve variants, and a worker pinned to fewer cores compiles for its
    # own thread count: other cache entries).
    warmed = set()
    for c in args.configs:
        extra, cores = _how(c) if c != "correct" else (["--workers", "1"], None)
        way = (cores or 0) if "--pin" not in extra else -1
        if way not in warmed:
            warmed.add(way)
            batch(clips, os.path.join(work, "warm"), extra, env, cores)
            print(f"warm-up {c} (load {load()})", flush=True)
    configs = {c: [] for c in args.configs}
    loads = [load()]
    for r in range(args.rounds):
        for c in args.configs:
            if c == "correct":
                wall, rep, cpu = correct_each(clips, os.path.join(work, "out"), env)
            else:
                extra, cores = _how(c)
                wall, rep, cpu = batch(clips, os.path.join(work, "out"), extra, env, cores)
            per = [row["wall_s"] for row in rep["rows"]]
            configs[c].append((wall, float(np.mean(per)), cpu))
            print(f"round {r + 1} {c}: {wall:.1f} s, {60 * args.clips / wall:.2f} videos/min, "
                  f"mean {np.mean(per):.2f} s per video, {cpu:.1f} machine CPU s (load {load()})",
                  flush=True)
            loads.append(load())
    ref = "local:1" if "local:1" in configs else args.configs[0]
    base = statistics.median(w for w, _, _ in configs[ref])
    w_, h_ = args.size
    lines = [f"`python -m bench.batch --clips {args.clips} --frames {args.frames} --size "
             f"{w_}x{h_} --rounds {args.rounds} --configs {' '.join(args.configs)}` "
             f"({args.clips} clips of {args.frames} frames at "
             f"{w_}x{h_}, one face each, CLI defaults: full mode, default preset, --fov 103, "
             f"x264 veryfast; correct: `jaxwarp correct` once per clip, in turn; commit {git_commit()}, {os.cpu_count()} cores; load "
             f"{loads[0]} before, {loads[-1]} after)", "",
             "| engine:workers | wall (s, median) | videos / min | vs " + ref
             + " | mean wall per video (s) | machine CPU s |", "|---|---|---|---|---|---|"]
    for c, runs in configs.items():
        wall = statistics.median(w for w, _, _ in runs)
        per = statistics.median(p for _, p, _ in runs)
        cpu = statistics.median(u for _, _, u in runs)
        lines.append(f"| {c} | {wall:.1f} | {60 * args.clips / wall:.2f} | {base / wall:.2f}x | "
                     f"{per:.2f} | {cpu:.0f} |")
    return lines


# -- the split of one long video --------------------------------------------------------------


def _options() -> dict:
    """The correction options `jaxwarp batch` gives its workers for SETTINGS."""
    from jaxwarp.batch._command import BATCH_KEYS
    from jaxwarp.cli import build_parser

    a = build_parser().parse_args(["batch", "x", "--out-dir", "x", *SETTINGS])
    return {k: v for k, v in vars(a).items() if k not in BATCH_KEYS}


def _perceive(worker, clip: str, work: str, name: str, frames: tuple, keep: tuple) -> dict:
    from jaxwarp.batch import Task

    out = os.path.join(work, f"{name}.pkl")
    r = worker.run(Task("perceive", name, clip, out, _options(), frames=frames, keep=keep))
    if r.status != "done":
        raise SystemExit(f"perceive {name}: {r.error}")
    with open(out, "rb") as fh:
        return pickle.load(fh)


def _solve(worker, clip: str, work: str, name: str, cfg, records, faces) -> np.ndarray:
    """The split's solve stage on these records (one part holding the whole video)."""
    from jaxwarp.batch import Task

    part = os.path.join(work, f"{name}.part.pkl")
    with open(part, "wb") as fh:
        pickle.dump({"cfg": cfg, "emit": (0, len(records)), "records": records,
                     "faces": dict(enumerate(faces))}, fh)
    out = os.path.join(work, f"{name}.meshes.npy")
    r = worker.run(Task("solve", name, clip, out, _options(), parts=(part,)))
    if r.status != "done":
        raise SystemExit(f"solve {name}: {r.error}")
    return np.load(out)


def _diff(m: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    d = np.linalg.norm(m.astype(np.float64) - ref, axis=-1).max(axis=(1, 2))
    return float(d.max()), float(np.percentile(d, 99))


def _same_lines(x: np.ndarray, y: np.ndarray) -> bool:
    return x.shape == y.shape and bool(np.allclose(x, y, atol=1e-3))


def _canonical(faces: list[list]) -> list[list]:
    """Faces with track ids renumbered by first appearance (two runs' trackers count from
    different numbers; which face is which is what matters)."""
    rank: dict = {}
    out = []
    for fs in faces:
        for f in fs:
            rank.setdefault(f[0], len(rank))
        out.append([(rank[f[0]], *f[1:]) for f in fs])
    return out


def _box_change(fa: list, fb: list) -> float:
    """The largest box-coordinate difference of the faces two runs give a frame (inf: other
    tracks)."""
    if sorted(f[0] for f in fa) != sorted(f[0] for f in fb):
        return float("inf")
    a, b = dict((f[0], f[1:]) for f in fa), dict((f[0], f[1:]) for f in fb)
    return max([float(np.abs(np.subtract(a[k], b[k])).max()) for k in a], default=0.0)


def segments(args, work: str, env) -> list[str]:
    """One long clip: one worker against --split across 2 workers for each warm-up."""
    import warnings

    from jaxwarp.batch import Worker, join_records, plan_segments
    from jaxwarp.batch._split import backfill_lead, detection_period, split_warmup

    def used(warm: int) -> int:
        """The warm-up the command uses for --split-warmup `warm` (raised to the window)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return split_warmup(warm)

    def shown(warm: int) -> str:
        return str(warm) if used(warm) == warm else f"{warm} -> {used(warm)}"

    clip = make_clips(os.path.join(work, "clips"), 1, args.frames, *args.size)[0]
    name = os.path.basename(clip)
    out1 = os.path.join(work, "one")
    batch([clip], out1, ["--workers", "1"], env)  # untimed: fills the compilation cache
    wall1, _, _ = batch([clip], out1, ["--workers", "1", "--save-meshes"], env)
    ref = np.load(os.path.join(out1, name + ".meshes.npy")).astype(np.float64)
    w_, h_ = args.size
    head = (f"`python -m bench.batch --segments --frames {args.frames} --size {w_}x{h_} "
            f"--split {args.split} --warmups {' '.join(map(str, args.warmups))}` (one face "
            f"crossing a wall of lines, CLI defaults: full mode, default preset; commit "
            f"{git_commit()}; load {load()} at the start)")
    lines = [head, "", "| workers | split | warm-up | segments | max vertex difference (px) | "
             "p99 per frame (px) | wall (s) |", "|---|---|---|---|---|---|---|",
             f"| 1 | - | - | 1 | 0 | 0 | {wall1:.1f} |"]
    splits = {}
    for warm in args.warmups:
        out = os.path.join(work, f"split{warm}")
        wall, rep, _ = batch([clip], out, ["--workers", "2", "--split", str(args.split),
                                           "--split-warmup", str(warm), "--save-meshes"], env)
        splits[warm] = np.load(os.path.join(out, name + ".meshes.npy"))
        mx, p99 = _diff(splits[warm], ref)
        lines.append(f"| 2 | {args.split} | {shown(warm)} | {rep['rows'][0]['segments']} | {mx:.4f} | "
                     f"{p99:.4f} | {wall:.1f} |")
        print(lines[-1], f"(load {load()})", flush=True)

    # why: perception at the segment starts, and what each part of it does to the meshes
    worker = Worker("bench", "inline")
    whole = _perceive(worker, clip, work, "whole", (0, args.frames), (0, args.frames))
    cfg, n = whole["cfg"], args.frames
    rec_w = whole["records"]
    faces_w = [whole["faces"][f] for f in range(n)]
    own = _solve(worker, clip, work, "own", cfg, rec_w, faces_w)
    mx, _ = _diff(own, ref)
    lines += ["", f"The split's joint solve of the whole video's own records against the "
              f"one-worker run: {mx:.2g} px (the solve is the same; the one-worker meshes were "
              f"saved as float32).", "",
              "| warm-up | frames whose faces differ (tracks / boxes) | largest box change (px) "
              "| frames whose lines differ | lines at the segment starts (one worker / split) | "
              "max diff, split faces + one worker's lines (px) | max diff, one worker's faces "
              "+ split lines (px) | max diff, both split (px) |",
              "|---|---|---|---|---|---|---|---|"]
    for warm in args.warmups:
        segs = plan_segments(n, args.split, used(warm), detection_period(), backfill_lead())
        parts = [_perceive(worker, clip, work, f"w{warm}s{s.index}", s.perceive, s.emit)
                 for s in segs]
        rec_s, faces_s = join_records(parts)
        fw, fs = _canonical(faces_w), _canonical(faces_s)
        moved = [_box_change(a, b) for a, b in zip(fw, fs)]
        tracks = sum(m == float("inf") for m in moved)
        boxes = sum(0 < m < float("inf") for m in moved)
        big = max([m for m in moved if m < float("inf")], default=0.0)
        lined = sum(not _same_lines(a.lines, b.lines) for a, b in zip(rec_w, rec_s))
        starts = "; ".join(f"{len(rec_w[s.emit[0]].lines)} / {len(rec_s[s.emit[0]].lines)}"
                           for s in segs[1:])
        mixed_a = [dataclasses.replace(s, lines=w.lines) for s, w in zip(rec_s, rec_w)]
        mixed_b = [dataclasses.replace(w, lines=s.lines) for s, w in zip(rec_s, rec_w)]
        da, _ = _diff(_solve(worker, clip, work, f"a{warm}", cfg, mixed_a, faces_s), ref)
        db, _ = _diff(_solve(worker, clip, work, f"b{warm}", cfg, mixed_b, faces_w), ref)
        ds, _ = _diff(splits[warm], ref)
        lines.append(f"| {shown(warm)} | {tracks} / {boxes} | {big:.2f} | {lined} | {starts} | "
                     f"{da:.4f} | {db:.4f} | {ds:.4f} |")
        print(lines[-1], f"(load {load()})", flush=True)
    lines.append(f"\n{n} frames; load {load()} at the end.")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--clips", type=int, default=8)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--size", type=lambda s: tuple(int(v) for v in s.split("x")),
                    default=(320, 240), help="WxH")
    ap.add_argument("--configs", nargs="+", default=["correct", "local:1", "local:2", "ray:2"],
                    help="ENGINE:WORKERS[:pin][:coresN] (pin: --pin; coresN: the whole batch "
                         "on N cores only, as under taskset), or correct (`jaxwarp correct` "
                         "once per clip, in turn)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--segments", action="store_true",
                    help="measure the split of one long video instead of throughput")
    ap.add_argument("--split", type=int, default=64)
    ap.add_argument("--warmups", type=int, nargs="+", default=[16, 32, 64])
    ap.add_argument("--results", help="also write the table to this markdown file")
    ap.add_argument("--cache", help="the compile cache to use and keep (default: an empty one, "
                                    "filled by the untimed warm-up and removed at the end)")
    args = ap.parse_args(argv)
    work = tempfile.mkdtemp(prefix="jaxwarp-bench-batch-")
    try:
        env = _env(os.path.abspath(args.cache) if args.cache else os.path.join(work, "jax-cache"))
        if args.segments:
            os.environ["JAXWARP_CACHE_DIR"] = env["JAXWARP_CACHE_DIR"]  # the in-process solves
        lines = segments(args, work, env) if args.segments else throughput(args, work, env)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    text = "\n".join(lines)
    print(text)
    if args.results:
        with open(args.results, "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
