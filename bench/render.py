"""Time `inverse_maps` and `render_frame` (medians over repeats) at three frame sizes.

    python -m bench.render [--repeats 15] [--threads 1] [--rows 49 --cols 65]

The mesh is the stereographic mesh (110 degree diagonal FOV) blended 70 % toward the grid plus a
Gaussian bump; `err max` / `err p99` are |F(map(o)) - o| over all output pixel centres, px.
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np

from jaxwarp.projection import focal_from_fov, stereographic_mesh, uniform_grid
from jaxwarp.render import inverse_maps, remap_frame, render_frame, warp_points

SIZES = ((640, 480), (1024, 768), (1920, 1080))


def bench_mesh(height: int, width: int, rows: int, cols: int) -> np.ndarray:
    """g + 0.7 (stereo(g) - g) + a Gaussian bump of 0.15 sigma at (0.7 W, 0.35 H), sigma = 0.08 W."""
    g = uniform_grid(height, width, rows, cols)
    m = g + 0.7 * (stereographic_mesh(g, height, width, focal_from_fov(110.0, height, width)) - g)
    sigma = 0.08 * width
    w = np.exp(-np.sum((g - [0.7 * width, 0.35 * height]) ** 2, axis=-1) / (2 * sigma**2))
    return m + w[..., None] * (sigma * np.array([0.15, -0.1]))


def median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (default: one core)")
    ap.add_argument("--rows", type=int, default=49)
    ap.add_argument("--cols", type=int, default=65)
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    rng = np.random.default_rng(0)
    print(f"mesh {args.cols}x{args.rows}, cv2 threads {args.threads}, median of {args.repeats}")
    print(f"{'size':>10} {'inverse_maps':>13} {'remap':>8} {'render_frame':>13} {'err max':>8} {'err p99':>8}")
    for width, height in SIZES:
        mesh = bench_mesh(height, width, args.rows, args.cols)
        frame = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
        map_x, map_y = inverse_maps(mesh, height, width)
        t_inv = median_ms(lambda: inverse_maps(mesh, height, width), args.repeats)
        t_remap = median_ms(lambda: remap_frame(frame, map_x, map_y), args.repeats)
        t_render = median_ms(lambda: render_frame(frame, mesh), args.repeats)
        src = np.stack([map_x + 0.5, map_y + 0.5], axis=-1).astype(np.float64)
        centres = np.stack(np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5), axis=-1)
        err = np.linalg.norm(warp_points(mesh, height, width, src) - centres, axis=-1)
        print(
            f"{width:>5}x{height:<4} {t_inv:>10.2f} ms {t_remap:>5.2f} ms {t_render:>10.2f} ms "
            f"{err.max():>8.3f} {np.percentile(err, 99):>8.3f}"
        )


if __name__ == "__main__":
    main()
