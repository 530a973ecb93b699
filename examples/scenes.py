"""Render a synthetic wide-angle clip to PNG frames and an mp4, optionally with its ground truth.

    python examples/scenes.py out_dir [--frames 60] [--size 640x480] [--fov 105] [--heads 3]
                              [--zoom 0.2] [--drop-boxes] [--seed 0] [--overlay]

--overlay draws the face boxes (green), the visible wall segments (red) and the landmarks (yellow).
"""

from __future__ import annotations

import argparse
import os

import cv2
import numpy as np

from jaxwarp.synthetic import Scene, make_scene


def overlay(scene: Scene, n: int) -> np.ndarray:
    """Frame n (RGB) with its boxes, visible wall segments and landmarks drawn on."""
    img = scene.frames[n].copy()
    for x0, y0, x1, y1 in scene.lines[n]:
        cv2.line(img, (round(x0), round(y0)), (round(x1), round(y1)), (255, 0, 0), 1, cv2.LINE_AA)
    for _, x0, y0, x1, y1 in scene.faces[n]:
        cv2.rectangle(img, (round(x0), round(y0)), (round(x1), round(y1)), (0, 255, 0), 1)
    for k in np.flatnonzero(scene.visible[n]):
        for x, y in scene.landmarks[n, k]:
            cv2.circle(img, (round(x), round(y)), 1, (255, 255, 0), -1)
    return img


def main() -> None:
    ap = argparse.ArgumentParser(description="Render a synthetic wide-angle clip.")
    ap.add_argument("out_dir")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    ap.add_argument("--fov", type=float, default=105.0, help="diagonal field of view, degrees")
    ap.add_argument("--heads", type=int, default=3)
    ap.add_argument("--zoom", type=float, default=0.0, help="focal grows to (1 + zoom) f0")
    ap.add_argument("--drop-boxes", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--overlay", action="store_true")
    args = ap.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))
    scene = make_scene(
        width, height, args.frames, fov=args.fov, heads=args.heads, zoom=args.zoom,
        drop_boxes=args.drop_boxes, seed=args.seed,
    )
    os.makedirs(args.out_dir, exist_ok=True)
    video = os.path.join(args.out_dir, "scene.mp4")
    writer = cv2.VideoWriter(video, cv2.VideoWriter_fourcc(*"mp4v"), scene.fps, (width, height))
    for n in range(scene.n_frames):
        img = overlay(scene, n) if args.overlay else scene.frames[n]
        bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
        cv2.imwrite(os.path.join(args.out_dir, f"frame_{n:04d}.png"), bgr)
        if writer.isOpened():
            writer.write(bgr)
    writer.release()
    print(f"{scene.n_frames} frames {width}x{height}, focal {np.mean(scene.focal):.1f} px -> {args.out_dir}")


if __name__ == "__main__":
    main()
