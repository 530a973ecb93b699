"""Peak memory of `jaxwarp correct` on a long video: it must stay flat in the video's length.

Makes a clip (default: 10 minutes of 1080p at 30 fps with an AAC tone, about 18,000 frames), then
runs `jaxwarp correct` on it in a subprocess per mode and reports each run's peak RSS (the child's
own, from wait4), wall time and whether it is within the budget (default 2 GB).

    python bench/video_memory.py                         # 10 min 1080p, full + window, real core
    python bench/video_memory.py --core stand-in         # the I/O plumbing only (fast core)
    python bench/video_memory.py --minutes 1 --method stereographic
    python bench/video_memory.py --clip existing.mp4 --modes window

`--core stand-in` swaps in the test suite's stand-in core (tests/cli_fakes.py: grid meshes, a
roll as the renderer) so the decode / process / encode path is measured on its own; with the real
core the perception and solver memory is included.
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
sys.path.insert(0, ROOT)

from jaxwarp import video as V  # noqa: E402

RUN_STAND_IN = ("import sys, cli_fakes; cli_fakes.install(); from jaxwarp.cli import main; "
                "sys.exit(main(sys.argv[1:]))")


def make_clip(path: str, minutes: float, width: int, height: int, fps: int) -> str:
    """A moving test pattern with a tone; frames are generated one at a time."""
    n = int(round(minutes * 60 * fps))
    yy, xx = np.mgrid[0:height, 0:width]
    base = np.empty((height, width, 3), np.uint8)
    base[..., 0] = (xx * 255 // max(1, width - 1)).astype(np.uint8)
    base[..., 1] = (yy * 255 // max(1, height - 1)).astype(np.uint8)
    base[..., 2] = (((xx // 64) + (yy // 64)) % 2 * 180 + 40).astype(np.uint8)

    def frames():
        for i in range(n):
            yield np.roll(base, 4 * i, axis=1)

    t = time.time()
    V.tone_clip(path, frames(), width=width, height=height, fps=fps, audio_rate=48000,
                preset="ultrafast", crf=23)
    print(f"made {path}: {n} frames {width}x{height} @ {fps} fps in {time.time() - t:.0f} s",
          flush=True)
    return path


def run(argv: list[str], stand_in: bool) -> tuple[int, float, float, str]:
    """Run the CLI in a child; returns (exit code, peak RSS MB, seconds, stderr tail)."""
    env = dict(os.environ)
    if stand_in:
        env["PYTHONPATH"] = os.pathsep.join([os.path.join(ROOT, "tests"), ROOT,
                                             env.get("PYTHONPATH", "")])
        cmd = [sys.executable, "-c", RUN_STAND_IN, *argv]
    else:
        env["PYTHONPATH"] = os.pathsep.join([ROOT, env.get("PYTHONPATH", "")])
        cmd = [sys.executable, "-m", "jaxwarp", *argv]
    t = time.time()
    with tempfile.TemporaryFile(mode="w+") as err:
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        tail = err.read()[-400:]
    return p.returncode, usage.ru_maxrss / 1024.0, time.time() - t, tail


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clip", help="an existing video to measure (default: make one)")
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--fps", type=int, default=30)
    ap.add_argument("--modes", nargs="+", default=["full", "window"])
    ap.add_argument("--method", default="ours")
    ap.add_argument("--core", choices=("real", "stand-in"), default="real")
    ap.add_argument("--budget-mb", type=float, default=2048.0)
    ap.add_argument("--workdir", default=None, help="where the clip and outputs go (default tmp)")
    args = ap.parse_args()

    work = args.workdir or tempfile.mkdtemp(prefix="jaxwarp-mem-")
    os.makedirs(work, exist_ok=True)
    clip = args.clip or make_clip(os.path.join(work, "long.mp4"), args.minutes, args.width,
                                  args.height, args.fps)
    info = V.probe(clip)
    print(f"clip: {info.width}x{info.height}, {info.frame_count} frames, {info.duration:.0f} s, "
          f"audio {info.audio_codec}", flush=True)
    modes = args.modes if args.method in ("ours",) else ["-"]
    ok = True
    print(f"{'method':>14} {'mode':>8} {'frames':>7} {'seconds':>8} {'fps':>6} {'peak MB':>8}  "
          f"within {args.budget_mb:.0f} MB")
    for mode in modes:
        out = os.path.join(work, f"out_{args.method}_{mode}.mp4")
        argv = ["correct", clip, out, "--fov", "103", "--method", args.method, "-q",
                "--x264-preset", "ultrafast", "--crf", "23"]
        if mode != "-":
            argv += ["--mode", mode]
        code, peak, secs, tail = run(argv, args.core == "stand-in")
        n = V.probe(out).frame_count if code == 0 and os.path.exists(out) else 0
        within = code == 0 and peak <= args.budget_mb and n == info.frame_count
        ok &= within
        print(f"{args.method:>14} {mode:>8} {n:>7} {secs:>8.0f} {n / max(secs, 1e-9):>6.1f} "
              f"{peak:>8.0f}  {'yes' if within else 'NO'}" + ("" if code == 0 else
                                                             f"  (exit {code}: {tail.strip()})"),
              flush=True)
        if os.path.exists(out):
            os.remove(out)
    if not args.workdir:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
