"""Synthetic solve problems for the benchmarks: moving faces and wall lines as `FrameData`.

No rendering: the boxes and segments are written down directly, so a 1000-frame problem is made
in seconds. Two faces 260 px across at 1024x768 (the sizes of the brief's measurement) move
toward the corners; a grid of wall lines stays outside the face regions.
"""

from __future__ import annotations

import numpy as np

import jaxwarp
from jaxwarp.projection import focal_from_fov


def face_boxes(n: int, height: int, width: int, size: float, heads: int = 2, seed: int = 0):
    """N lists of (track_id, x0, y0, x1, y1): heads easing from near the centre to the corners."""
    rng = np.random.default_rng(seed)
    c = np.array([width / 2, height / 2])
    corners = np.array([[0, 0], [width, 0], [width, height], [0, height]], float)
    order = rng.permutation(4)[:heads]
    u = np.linspace(0, 1, n) if n > 1 else np.zeros(1)
    ease = 3 * u**2 - 2 * u**3
    out = []
    for t in range(n):
        boxes = []
        for k, corner in enumerate(corners[order]):
            # a slow back-and-forth over the clip, so long clips keep moving
            frac = 0.25 + 0.45 * (0.5 - 0.5 * np.cos(2 * np.pi * ease[t] * max(1, n // 150)))
            p = c + frac * (corner - c)
            h = size / 2
            boxes.append((k, p[0] - h, p[1] - h, p[0] + h, p[1] + h))
        out.append(boxes)
    return out


def wall_lines(faces, height: int, width: int, spacing: float = 64.0, expand: float = 2.0):
    """Horizontal and vertical segments on a grid, cut out of the 2x face boxes."""
    segs = []
    for y in np.arange(spacing / 2, height, spacing):
        segs.append((0.0, y, float(width), y))
    for x in np.arange(spacing / 2, width, spacing):
        segs.append((x, 0.0, x, float(height)))
    segs = np.array(segs)
    out = []
    for boxes in faces:
        keep = []
        for x0, y0, x1, y1 in segs:
            pieces = [(x0, y0, x1, y1)]
            for _, bx0, by0, bx1, by1 in boxes:
                cx, cy = (bx0 + bx1) / 2, (by0 + by1) / 2
                hw, hh = expand * (bx1 - bx0) / 2, expand * (by1 - by0) / 2
                nxt = []
                for px0, py0, px1, py1 in pieces:
                    if py0 == py1 and cy - hh < py0 < cy + hh:  # horizontal through the box
                        if px0 < cx - hw:
                            nxt.append((px0, py0, min(px1, cx - hw), py1))
                        if px1 > cx + hw:
                            nxt.append((max(px0, cx + hw), py0, px1, py1))
                    elif px0 == px1 and cx - hw < px0 < cx + hw:
                        if py0 < cy - hh:
                            nxt.append((px0, py0, px1, min(py1, cy - hh)))
                        if py1 > cy + hh:
                            nxt.append((px0, max(py0, cy + hh), px1, py1))
                    else:
                        nxt.append((px0, py0, px1, py1))
                pieces = [p for p in nxt if np.hypot(p[2] - p[0], p[3] - p[1]) > 8]
            keep.extend(pieces)
        out.append(np.array(keep, float).reshape(-1, 4))
    return out


def problem(n: int, preset: str = "paper", height: int = 768, width: int = 1024,
            face_size: float = 260.0, fov: float = 100.0, **overrides):
    """(cfg, frame data list) of an n-frame problem."""
    cfg = jaxwarp.make_config(preset, height=height, width=width, **overrides)
    focal = focal_from_fov(fov, height, width)
    faces = face_boxes(n, height, width, face_size)
    lines = wall_lines(faces, height, width)
    data = [jaxwarp.frame_data(cfg, focal, faces[t], None, lines[t]) for t in range(n)]
    return cfg, data
