"""`jaxwarp batch` throughput: short clips with 1 and 2 local workers and with Ray (a local
instance), as videos per minute and the scaling against one local worker; and, with
`--segments`, how close a long video split across workers comes to one worker's meshes.

Each configuration is the real command (`python -m jaxwarp batch ...` in a subprocess, worker
start-up included), after one untimed run that fills the persistent compile cache, so every
configuration starts its workers from a warm cache, as a user's second batch does. Rounds are
interleaved (1, 2, Ray, 1, 2, Ray, ...) so that a change in the machine's load hits all of them;
the table gives the median per configuration and `uptime`'s load around the runs.

    python -m bench.batch                                          # 8 clips, 48 frames, 320x240
    python -m bench.batch --clips 8 --frames 48 --size 320x240 --rounds 2 --results bench/results/batch.md
    python -m bench.batch --segments --frames 384 --split 128 --warmups 64 128 256
"""

from __future__ import annotations

import argparse
import json
import os
import resource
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


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def batch(inputs, out: str, extra: list[str], env) -> tuple[float, dict, float]:
    """Run `jaxwarp batch` in a subprocess; (wall seconds, report, CPU seconds of the batch
    and the worker processes it waited for: local workers, not Ray's)."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "jaxwarp", "batch", *inputs, "--out-dir", out, *SETTINGS,
           *extra]
    c0, t0 = _cpu(), time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    with open(os.path.join(out, "report.json")) as fh:
        return wall, json.load(fh), cpu


def _env(cache: str) -> dict:
    return dict(os.environ, PYTHONPATH=ROOT, JAX_COMPILATION_CACHE_DIR=cache)


def throughput(args, work: str, env) -> list[str]:
    clips = make_clips(os.path.join(work, "clips"), args.clips, args.frames, *args.size)
    batch(clips[:1], os.path.join(work, "warm"), ["--workers", "1"], env)  # fill the cache
    configs = {c: [] for c in args.configs}
    loads = [load()]
    for r in range(args.rounds):
        for c in args.configs:
            engine, k, *how = c.split(":")
            extra = (["--workers", k] + (["--ray"] if engine == "ray" else [])
                     + (["--pin"] if "pin" in how else []))
            wall, rep, cpu = batch(clips, os.path.join(work, "out"), extra, env)
            per = [row["wall_s"] for row in rep["rows"]]
            configs[c].append((wall, float(np.mean(per)), cpu))
            print(f"round {r + 1} {c}: {wall:.1f} s, {60 * args.clips / wall:.2f} videos/min, "
                  f"mean {np.mean(per):.2f} s per video, {cpu:.1f} CPU s (load {load()})",
                  flush=True)
            loads.append(load())
    base = statistics.median(w for w, _, _ in configs[args.configs[0]])
    w_, h_ = args.size
    lines = [f"`python -m bench.batch --clips {args.clips} --frames {args.frames} --size "
             f"{w_}x{h_} --rounds {args.rounds}` ({args.clips} clips of {args.frames} frames at "
             f"{w_}x{h_}, one face each, CLI defaults: full mode, default preset, --fov 103, "
             f"x264 veryfast; commit {git_commit()}, {os.cpu_count()} cores; load "
             f"{loads[0]} before, {loads[-1]} after)", "",
             "| engine:workers | wall (s, median) | videos / min | vs " + args.configs[0]
             + " | mean wall per video (s) | CPU s (local only) |", "|---|---|---|---|---|---|"]
    for c, runs in configs.items():
        wall = statistics.median(w for w, _, _ in runs)
        per = statistics.median(p for _, p, _ in runs)
        cpu = statistics.median(u for _, _, u in runs)
        lines.append(f"| {c} | {wall:.1f} | {60 * args.clips / wall:.2f} | {base / wall:.2f}x | "
                     f"{per:.2f} | {cpu:.0f} |")
    return lines


def segments(args, work: str, env) -> list[str]:
    """One long clip: one worker against --split across 2 workers for each warm-up."""
    clip = make_clips(os.path.join(work, "clips"), 1, args.frames, *args.size)[0]
    out1 = os.path.join(work, "one")
    wall1, _, _ = batch([clip], out1, ["--workers", "1", "--save-meshes"], env)
    ref = np.load(os.path.join(out1, os.path.basename(clip) + ".meshes.npy"))
    w_, h_ = args.size
    lines = [f"`python -m bench.batch --segments --frames {args.frames} --size {w_}x{h_} "
             f"--split {args.split} --warmups {' '.join(map(str, args.warmups))}` (one face "
             f"crossing, wall lines, CLI defaults; commit {git_commit()}; load {load()})", "",
             "| workers | split | warm-up | max vertex difference (px) | p99 per frame (px) | "
             "wall (s) |", "|---|---|---|---|---|---|",
             f"| 1 | - | - | 0 | 0 | {wall1:.1f} |"]
    for warm in args.warmups:
        out = os.path.join(work, f"split{warm}")
        wall, rep, _ = batch([clip], out, ["--workers", "2", "--split", str(args.split),
                                           "--split-warmup", str(warm), "--save-meshes"], env)
        m = np.load(os.path.join(out, os.path.basename(clip) + ".meshes.npy"))
        d = np.linalg.norm(m - ref, axis=-1).max(axis=(1, 2))
        lines.append(f"| 2 | {args.split} | {warm} | {d.max():.4f} | "
                     f"{np.percentile(d, 99):.4f} | {wall:.1f} |")
        print(lines[-1], f"(segments {rep['rows'][0]['segments']}, load {load()})", flush=True)
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--clips", type=int, default=8)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--size", type=lambda s: tuple(int(v) for v in s.split("x")),
                    default=(320, 240), help="WxH")
    ap.add_argument("--configs", nargs="+", default=["local:1", "local:2", "ray:2"],
                    help="ENGINE:WORKERS[:pin] (pin: --pin)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--segments", action="store_true",
                    help="measure the split of one long video instead of throughput")
    ap.add_argument("--split", type=int, default=128)
    ap.add_argument("--warmups", type=int, nargs="+", default=[64, 128, 256])
    ap.add_argument("--results", help="also write the table to this markdown file")
    args = ap.parse_args(argv)
    work = tempfile.mkdtemp(prefix="jaxwarp-bench-batch-")
    try:
        env = _env(os.path.join(work, "jax-cache"))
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
