"""What two cores give on this machine: each kernel a batch worker runs, alone on one core and then
twice at once (one copy pinned to each core), as the speed-up 2 x t_alone / t_pair.

`jaxwarp batch`'s target is two local workers at >= 1.7x one. This asks what the machine itself
allows for the same kinds of work, with nothing of the batch engine in the way: each copy is a
fresh process pinned to one core with one thread everywhere (OpenCV, onnxruntime, BLAS, XLA,
the codecs), that warms up untimed and then repeats its kernel for a fixed count. A speed-up of
2.0 means the two cores share nothing that kernel needs; less means they do (the cache, the
memory bandwidth, or a hypervisor that runs both virtual cores on one physical core's threads).

Kernels:
    python   a pure-Python integer loop (the core alone);
    matmul   a 192 x 192 float32 matrix product (in the core's L2);
    stream   a 64 MB array copy (memory bandwidth);
    detect   the shipped CenterFace model on a 640x480 frame (onnxruntime);
    remap    `cv2.remap` of a 640x480 frame with a float table;
    encode   x264 (`veryfast`) of 640x480 frames through PyAV;
    solve    `jaxwarp.correct_video` on a 16-frame 640x480 clip with true faces and masks (line detection, solve, render);
    worker   the same clip end to end with perception on (what a batch worker runs per frame,
             without the file I/O).

    python -m bench.cores                       # every kernel
    python -m bench.cores --only stream solve --results bench/results/cores.md
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from bench._common import ROOT, git_commit

KERNELS = ("python", "matmul", "stream", "detect", "remap", "encode", "solve", "worker")
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"}


def load() -> str:
    return "/".join(f"{v:.1f}" for v in os.getloadavg())


def _clip(n: int = 16):
    from jaxwarp.testing import FaceMotion, lfw_face, render_clip, vary_face

    mo = [FaceMotion(vary_face(lfw_face(1), 1), (0.25, 0.4), (0.15, 0.3), 0.3),
          FaceMotion(vary_face(lfw_face(2), 2), (0.7, 0.6), (0.85, 0.7), 0.3)]
    return render_clip(480, 640, mo, n, fov_deg=103, seed=0)


def _kernel(name: str):
    """(step, steps): the step runs once untimed (the warm-up), then `steps` times timed."""
    import numpy as np

    if name == "python":
        def step():
            s = 0
            for i in range(2_000_000):
                s += i * i
        return step, 16
    if name == "matmul":
        a = np.random.default_rng(0).standard_normal((192, 192), dtype=np.float32)

        def step():
            for _ in range(400):
                a @ a
        return step, 10
    if name == "stream":
        a = np.ones(16 << 20, np.float32)
        b = np.empty_like(a)

        def step():
            for _ in range(20):
                np.copyto(b, a)
        return step, 16
    if name == "detect":
        from jaxwarp.perception import _models

        _models.set_num_threads(1)
        sess = _models.session("centerface.onnx")
        x = np.random.default_rng(0).random((1, 3, 480, 640), dtype=np.float32)

        def step():
            sess.run(None, {"input.1": x})
        return step, 30
    if name == "remap":
        import cv2

        cv2.setNumThreads(1)
        img = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
        yy, xx = np.mgrid[0:480, 0:640].astype(np.float32)
        mx, my = xx + 0.3 * np.sin(yy / 40), yy + 0.3 * np.cos(xx / 40)

        def step():
            for _ in range(20):
                cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return step, 10
    if name == "encode":
        import av

        frames = [np.random.default_rng(k).integers(0, 255, (480, 640, 3), dtype=np.uint8) // 4 * 4
                  for k in range(8)]

        def step():
            out = av.open(os.devnull, "w", format="mp4")
            st = out.add_stream("libx264", rate=24, options={"preset": "veryfast", "threads": "1"})
            st.width, st.height, st.pix_fmt = 640, 480, "yuv420p"
            st.codec_context.thread_count = 1
            for f in frames * 3:
                out.mux(st.encode(av.VideoFrame.from_ndarray(f, format="rgb24")))
            out.mux(st.encode())
            out.close()
        return step, 6
    if name in ("solve", "worker"):
        import math

        import jaxwarp

        video, truth = _clip()
        focal = 0.5 * math.hypot(640, 480) / math.tan(math.radians(103) / 2)
        faces = [[(i, *map(float, b)) for i, b in sorted(fr.items())] for fr in truth.boxes]
        masks, lines = truth.masks, None

        def step():
            if name == "solve":
                jaxwarp.correct_video(video, focal, faces=faces, masks=masks)
            else:
                jaxwarp.correct_video(video, focal)
        return step, 2
    raise ValueError(f"unknown kernel {name!r}; choose from {', '.join(KERNELS)}")


def child(name: str, core: int) -> None:
    """Run one kernel pinned to `core`: warm up, then print the timed steps' seconds as JSON."""
    os.sched_setaffinity(0, {core})
    step, steps = _kernel(name)
    step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    print(json.dumps({"kernel": name, "core": core, "s": time.perf_counter() - t0}))


def run(name: str, cores: list[int]) -> list[float]:
    """Start one copy of the kernel per core at once; each copy's timed seconds."""
    env = dict(os.environ, **ONE_THREAD, PYTHONPATH=str(ROOT))
    procs = [subprocess.Popen([sys.executable, "-m", "bench.cores", "--child", name, str(c)],
                              stdout=subprocess.PIPE, env=env, cwd=str(ROOT), text=True)
             for c in cores]
    out = []
    for p in procs:
        so, _ = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"kernel {name} failed (exit {p.returncode})")
        out.append(json.loads(so.strip().splitlines()[-1])["s"])
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="+", choices=KERNELS, default=list(KERNELS))
    ap.add_argument("--rounds", type=int, default=2, help="alone/pair rounds per kernel (the table gives the medians)")
    ap.add_argument("--results", default=None, help="write the table (markdown) here")
    ap.add_argument("--child", nargs=2, metavar=("KERNEL", "CORE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(args.child[0], int(args.child[1]))
        return
    if len(os.sched_getaffinity(0)) < 2:
        raise SystemExit("bench.cores needs two cores")
    import statistics

    rows = [f"`python -m bench.cores --only {' '.join(args.only)} --rounds {args.rounds}`, commit "
            f"{git_commit()}, {os.cpu_count()} cores, load at the start {load()}", "",
            "| kernel | alone on core 0 (s) | alone on core 1 (s) | two at once (s, the slower) | speed-up of two | per round |",
            "|---|---|---|---|---|---|"]
    for name in args.only:
        a0, a1, pair, ups = [], [], [], []
        for _ in range(args.rounds):
            a0 += run(name, [0])
            a1 += run(name, [1])
            pair.append(max(run(name, [0, 1])))
            ups.append((a0[-1] + a1[-1]) / pair[-1])
        t0, t1, tp = statistics.median(a0), statistics.median(a1), statistics.median(pair)
        row = (f"| {name} | {t0:.2f} | {t1:.2f} | {tp:.2f} | **{(t0 + t1) / tp:.2f}x** | "
               f"{' / '.join(f'{u:.2f}' for u in ups)} |")
        rows.append(row)
        print(row, flush=True)
    rows += ["", f"load at the end {load()}"]
    text = "\n".join(rows) + "\n"
    print(text)
    if args.results:
        with open(args.results, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
