"""Peak memory of `jaxwarp correct` on a long video: it must stay flat in the video's length.

Makes a clip (default: 10 minutes of 1080p at 30 fps with an AAC tone, about 18,000 frames), then
runs `jaxwarp correct` on it in a subprocess per mode and reports each run's peak RSS (the child's
own, from wait4), its RSS over the run (the largest sample in each quarter of the run time), wall
time and whether it is within the budget (default 2 GB).

    python -m bench.video_memory                         # 10 min 1080p, full + window
    python -m bench.video_memory --minutes 0.5 1 2 --results bench/results/video_memory.md
    python -m bench.video_memory --minutes 1 --method stereographic   # the I/O path alone
    python -m bench.video_memory --clip existing.mp4 --modes window

The flatness check that was a test (each run is a fresh `jaxwarp correct` with the real core;
both lengths are longer than full mode's 128-frame block, so both solve blocks of one size):

    python -m bench.video_memory --frames 200 600 --width 128 --height 96 --faces 0 \
        --modes full window --set rows=33 --set cols=45 --flat-mb 150

`--flat-mb X` fails the run (exit 1) when, in a mode, the longest clip's peak RSS exceeds the
shortest's by more than X MB: solving every frame as one block, as full mode once did, grows the
peak by about 480 MB from 200 to 600 frames at this mesh. (A clip shorter than one block is
solved as one smaller block, so it is no baseline: 40 against 400 frames at 256x192 and the
default mesh differ by 300 MB in full mode for that reason alone.)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

from jaxwarp import video as V  # noqa: E402
from jaxwarp.testing import tone_clip

def _face_sprite(height: int) -> tuple[np.ndarray, np.ndarray]:
    """A real face (the astronaut photo from scikit-image), `height` px tall, with a soft oval
    alpha: the sprite the clip's moving faces are made of."""
    import cv2
    from skimage import data

    crop = data.astronaut()[20:230, 140:320]
    w = int(round(height * crop.shape[1] / crop.shape[0]))
    img = cv2.resize(crop, (w, height), interpolation=cv2.INTER_AREA).astype(np.float32)
    yy, xx = np.mgrid[0:height, 0:w]
    r = ((xx - w / 2) / (0.5 * w)) ** 2 + ((yy - height / 2) / (0.5 * height)) ** 2
    alpha = np.clip((1.0 - r) / 0.15, 0.0, 1.0)[..., None].astype(np.float32)
    return img, alpha


def face_positions(i: int, n_faces: int, width: int, height: int, fps: int,
                   size: int) -> list[tuple[int, int]]:
    """Top-left corners of the faces in frame i: each sweeps across the frame and back (period
    12 s, phases spread), at its own height, so faces cross the corners and the centre."""
    out = []
    for k in range(n_faces):
        phase = 2 * np.pi * (i / (12.0 * fps) + k / max(1, n_faces))
        u = 0.5 - 0.5 * np.cos(phase)  # 0..1..0
        x = u * (width - size)
        y = (0.08 + 0.84 * (k + 0.5) / n_faces) * height - size / 2
        out.append((int(round(x)), int(round(np.clip(y, 0, height - size)))))
    return out


def make_clip(path: str, minutes: float, width: int, height: int, fps: int,
              faces: int = 2) -> str:
    """A moving test pattern (gradients and a checkerboard: lines) with `faces` real faces
    sweeping across it, and a tone; frames are generated one at a time."""
    n = int(round(minutes * 60 * fps))
    yy, xx = np.mgrid[0:height, 0:width]
    base = np.empty((height, width, 3), np.uint8)
    base[..., 0] = (xx * 255 // max(1, width - 1)).astype(np.uint8)
    base[..., 1] = (yy * 255 // max(1, height - 1)).astype(np.uint8)
    base[..., 2] = (((xx // 64) + (yy // 64)) % 2 * 180 + 40).astype(np.uint8)
    size = int(round(0.25 * height))
    sprite, alpha = _face_sprite(size) if faces else (None, None)

    def frames():
        for i in range(n):
            f = np.roll(base, 4 * i, axis=1)
            for x, y in face_positions(i, faces, width, height, fps, sprite.shape[1]
                                       if faces else 0):
                h, w = sprite.shape[:2]
                region = f[y:y + h, x:x + w].astype(np.float32)
                f[y:y + h, x:x + w] = (alpha * sprite + (1 - alpha) * region).astype(np.uint8)
            yield f

    t = time.time()
    tone_clip(path, frames(), width=width, height=height, fps=fps, audio_rate=48000,
                preset="ultrafast", crf=23)
    print(f"made {path}: {n} frames {width}x{height} @ {fps} fps, {faces} faces, in "
          f"{time.time() - t:.0f} s", flush=True)
    return path


def _rss_mb(pid: int) -> float | None:
    """A live process's resident set size (Linux /proc), MB; None where it cannot be read."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def quarter_peaks(samples: list[tuple[float, float]], seconds: float) -> list[float | None]:
    """The largest RSS sample in each quarter of the run's time, MB (None: no sample there)."""
    out: list[float | None] = [None] * 4
    for t, mb in samples:
        q = min(3, int(4 * t / max(seconds, 1e-9)))
        out[q] = mb if out[q] is None else max(out[q], mb)
    return out


def run(argv: list[str], every: float = 2.0):
    """Run the CLI in a child; returns (exit code, peak RSS MB, seconds, stderr tail, samples):
    the peak is the child's own (wait4), `samples` its RSS every `every` s as (seconds, MB)."""
    import threading

    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([ROOT, env.get("PYTHONPATH", "")])
    cmd = [sys.executable, "-m", "jaxwarp", *argv]
    t = time.time()
    samples: list[tuple[float, float]] = []
    done = threading.Event()
    with tempfile.TemporaryFile(mode="w+") as err:
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err)

        def sample():
            while not done.wait(every):
                mb = _rss_mb(p.pid)
                if mb is not None:
                    samples.append((time.time() - t, mb))

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        _, status, usage = os.wait4(p.pid, 0)
        done.set()
        sampler.join()
        p.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        tail = err.read()[-400:]
    return p.returncode, usage.ru_maxrss / 1024.0, time.time() - t, tail, samples


def measure(clip: str, work: str, mode: str, args) -> dict:
    """One `jaxwarp correct` run on `clip`: frames out, seconds, peak RSS, exit code."""
    info = V.probe(clip)
    out = os.path.join(work, f"out_{args.method}_{mode}.mp4")
    argv = ["correct", clip, out, "--fov", "103", "--method", args.method, "-q",
            "--x264-preset", "ultrafast", "--crf", "23"]
    if mode != "-":
        argv += ["--mode", mode]
    for setting in args.set or ():
        argv += ["--set", setting]
    code, peak, secs, tail, samples = run(argv, args.sample_every)
    n = V.probe(out).frame_count if code == 0 and os.path.exists(out) else 0
    if os.path.exists(out):
        os.remove(out)
    return dict(mode=mode, minutes=info.duration / 60.0, frames_in=info.frame_count, frames=n,
                seconds=secs, peak=peak, code=code, tail=tail.strip(),
                quarters=quarter_peaks(samples, secs),
                within=code == 0 and peak <= args.budget_mb and n == info.frame_count)


def slope_mb_per_minute(rows: list[dict], mode: str) -> float | None:
    """Least-squares slope of peak RSS against the clip's length, MB per minute."""
    pts = [(r["minutes"], r["peak"]) for r in rows if r["mode"] == mode and r["code"] == 0]
    if len({m for m, _ in pts}) < 2:
        return None
    return float(np.polyfit([m for m, _ in pts], [p for _, p in pts], 1)[0])


def _versions() -> str:
    import platform

    out = [f"python {platform.python_version()}"]
    for name in ("jax", "numpy", "av", "onnxruntime", "cv2"):
        try:
            out.append(f"{name} {__import__(name).__version__}")
        except Exception:  # noqa: BLE001 - a missing optional package is just not listed
            pass
    return ", ".join(out)


def _quarters(r: dict) -> str:
    return " / ".join("–" if q is None else f"{q:.0f}" for q in r["quarters"])


def write_results(path: str, rows: list[dict], args, command: str, commit: str, load0, load1,
                  t0) -> None:
    """The runs as a markdown table, with the command, commit, versions and machine load."""
    import platform

    lines = [
        "# Peak memory of `jaxwarp correct` against the video's length",
        "",
        f"`{command}` at commit {commit}: {args.width}x{args.height} at {args.fps} fps, "
        f"{args.faces} real faces moving across a test pattern (plus an AAC tone), method "
        f"{args.method}; {platform.machine()}, {os.cpu_count()} cores, "
        f"load average {load0[0]:.1f} / {load0[1]:.1f} / {load0[2]:.1f} at the start and "
        f"{load1[0]:.1f} / {load1[1]:.1f} / {load1[2]:.1f} at the end, "
        f"{(time.time() - t0) / 60:.0f} min in all; {_versions()}.",
        "",
        "Peak RSS is the child process's own (`wait4`), budget "
        f"{args.budget_mb:.0f} MB. The quarters are the largest of the child's RSS samples "
        f"(every {args.sample_every:g} s, /proc) in each quarter of its run time: in a long run, "
        "memory that creeps with the length shows as rising quarters (a short run's first "
        "quarters are the start-up).",
        "",
        "| mode | minutes | frames in | frames out | seconds | fps | peak RSS (MB) | "
        "largest RSS sample in each quarter of the run (MB) | within |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['mode']} | {r['minutes']:.2f} | {r['frames_in']} | {r['frames']} | "
                     f"{r['seconds']:.0f} | {r['frames'] / max(r['seconds'], 1e-9):.1f} | "
                     f"{r['peak']:.0f} | {_quarters(r)} | {'yes' if r['within'] else 'NO'}"
                     + ("" if r["code"] == 0 else f" (exit {r['code']})") + " |")
    lines.append("")
    for mode in dict.fromkeys(r["mode"] for r in rows):
        k = slope_mb_per_minute(rows, mode)
        if k is not None:
            lines.append(f"- {mode}: peak RSS slope {k:+.1f} MB per minute of video.")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clip", help="an existing video to measure (default: make one)")
    ap.add_argument("--minutes", type=float, nargs="+", default=[10.0],
                    help="clip lengths to make and measure (default 10)")
    ap.add_argument("--frames", type=int, nargs="+", default=None,
                    help="clip lengths in frames instead of --minutes")
    ap.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="a solver setting passed to jaxwarp correct (e.g. rows=33)")
    ap.add_argument("--flat-mb", type=float, default=None,
                    help="fail when a mode's peak grows by more than this from the shortest "
                         "clip to the longest")
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--fps", type=int, default=30)
    ap.add_argument("--faces", type=int, default=2, help="real faces moving in the clip (0: none)")
    ap.add_argument("--modes", nargs="+", default=["full", "window"])
    ap.add_argument("--method", default="ours")
    ap.add_argument("--budget-mb", type=float, default=2048.0)
    ap.add_argument("--workdir", default=None, help="where the clip and outputs go (default tmp)")
    ap.add_argument("--results", default=None, help="write a markdown table here")
    ap.add_argument("--sample-every", type=float, default=2.0,
                    help="seconds between samples of the child's RSS (default 2)")
    args = ap.parse_args()
    command = "python -m bench.video_memory " + " ".join(
        a for a in sys.argv[1:] if not a.startswith("--workdir") and a != args.workdir)

    from bench._common import git_commit

    t0, load0, commit = time.time(), os.getloadavg(), git_commit()  # the code this run uses
    work = args.workdir or tempfile.mkdtemp(prefix="jaxwarp-mem-")
    os.makedirs(work, exist_ok=True)
    modes = args.modes if args.method in ("ours",) else ["-"]
    rows: list[dict] = []
    print(f"{'method':>14} {'mode':>8} {'frames':>7} {'seconds':>8} {'fps':>6} {'peak MB':>8}  "
          f"within {args.budget_mb:.0f} MB", flush=True)
    lengths = args.minutes if args.frames is None else [n / (60.0 * args.fps)
                                                         for n in args.frames]
    for minutes in ([None] if args.clip else lengths):
        clip = args.clip or make_clip(os.path.join(work, f"clip_{minutes:g}min.mp4"), minutes,
                                      args.width, args.height, args.fps, args.faces)
        for mode in modes:
            r = measure(clip, work, mode, args)
            rows.append(r)
            print(f"{args.method:>14} {mode:>8} {r['frames']:>7} {r['seconds']:>8.0f} "
                  f"{r['frames'] / max(r['seconds'], 1e-9):>6.1f} {r['peak']:>8.0f}  "
                  f"{'yes' if r['within'] else 'NO'}  (quarters {_quarters(r)} MB)"
                  + ("" if r["code"] == 0 else f"  (exit {r['code']}: {r['tail']})"), flush=True)
            if args.results:
                write_results(args.results, rows, args, command, commit, load0, os.getloadavg(),
                              t0)
        if not args.clip:
            os.remove(clip)
    flat = True
    for mode in modes:
        k = slope_mb_per_minute(rows, mode)
        if k is not None:
            print(f"{mode}: peak RSS slope {k:+.1f} MB per minute of video", flush=True)
        runs = sorted((r["frames_in"], r["peak"]) for r in rows if r["mode"] == mode)
        if args.flat_mb is not None and len(runs) > 1:
            grow = runs[-1][1] - runs[0][1]
            ok = grow <= args.flat_mb
            flat &= ok
            print(f"{mode}: peak {runs[0][1]:.0f} MB at {runs[0][0]} frames, {runs[-1][1]:.0f} MB "
                  f"at {runs[-1][0]}: {grow:+.0f} MB, {'flat' if ok else 'NOT flat'} (limit "
                  f"{args.flat_mb:g} MB)", flush=True)
    if not args.workdir:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    return 0 if flat and all(r["within"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
