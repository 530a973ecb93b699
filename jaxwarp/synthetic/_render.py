"""Rendering of the synthetic scenes, by ray casting (numpy + OpenCV only).

A pinhole camera at the origin looks down +Z (x right, y down); pixel centre (j + 0.5, i + 0.5) is
the ray d = ((x - W/2) / f, (y - H/2) / f, 1). A fronto-parallel back wall lies behind everything,
carrying an optional brick pattern and long straight lines at any angle on a textured background
(its depth only scales the pattern, so the pattern is defined in the image units of the reference
focal f0); spheres ("heads") of radius HEAD_RADIUS metres, each textured with a face photo, face
the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["HEAD_RADIUS", "HAIR", "sphere_silhouette", "cap_landmarks"]

HEAD_RADIUS = 0.11  # metres
HAIR = np.array([92.0, 64.0, 40.0], dtype=np.float32)
LIGHT = np.array([-0.35, -0.55, -1.0]) / np.linalg.norm([-0.35, -0.55, -1.0])  # toward the light


# ----------------------------------------------------------------------------------------------
# geometry
# ----------------------------------------------------------------------------------------------


def _project(points: np.ndarray, focal: float, height: int, width: int) -> np.ndarray:
    """Pinhole projection (..., 3) -> (..., 2): x = f X / Z + W/2, y = f Y / Z + H/2."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack(
        [focal * p[..., 0] / p[..., 2] + width / 2, focal * p[..., 1] / p[..., 2] + height / 2], -1
    )


def _face_frame(centre: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orthonormal frame of a head facing the camera: a toward the camera, e1 ~ image right, e2 ~ down.

    a = -C / |C|, e1 = unit(x - (x . a) a), e2 = e1 x a.
    """
    a = -centre / np.linalg.norm(centre)
    e1 = np.array([1.0, 0.0, 0.0]) - a[0] * a
    e1 /= np.linalg.norm(e1)
    return a, e1, np.cross(e1, a)


def sphere_silhouette(
    centre: np.ndarray, radius: float, focal: float, height: int, width: int, n: int = 180
) -> np.ndarray:
    """Image of a sphere's occluding contour, (n, 2).

    The contour is the circle of tangent points: centre C (1 - R^2/|C|^2), radius R sqrt(1 - R^2/|C|^2),
    in the plane normal to C.
    """
    c = np.asarray(centre, dtype=np.float64)
    d2 = float(c @ c)
    a, e1, e2 = _face_frame(c)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rho = radius * math.sqrt(1 - radius**2 / d2)
    pts = c * (1 - radius**2 / d2) + rho * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
    return _project(pts, focal, height, width)


def _silhouette_radius(centre: np.ndarray, radius: float, focal: float) -> float:
    """sqrt(a b) of the silhouette ellipse: with sin(alpha) = R/|C| and beta the angle of C off axis,
    b = f sin(alpha) / sqrt(cos^2 beta - sin^2 alpha), a = f sin(alpha) cos(alpha) / (cos^2 beta - sin^2 alpha).
    """
    dist = float(np.linalg.norm(centre))
    sa = radius / dist
    cb2 = (centre[2] / dist) ** 2
    q = cb2 - sa * sa
    b = focal * sa / math.sqrt(q)
    a = focal * sa * math.sqrt(1 - sa * sa) / q
    return math.sqrt(a * b)


def cap_landmarks(centre: np.ndarray, radius: float, rings=((0, 1), (20, 6), (40, 8), (60, 10))) -> np.ndarray:
    """3-D landmarks (P, 3) on the camera-facing cap: rings at polar angles gamma (degrees) around a.

    P = C + R (cos(gamma) a + sin(gamma) (cos(psi) e1 + sin(psi) e2)), psi evenly spaced per ring.
    """
    a, e1, e2 = _face_frame(np.asarray(centre, dtype=np.float64))
    pts = []
    for gamma_deg, count in rings:
        g = math.radians(gamma_deg)
        for k in range(count):
            psi = 2 * math.pi * k / count + 0.3 * gamma_deg / 20
            n = math.cos(g) * a + math.sin(g) * (math.cos(psi) * e1 + math.sin(psi) * e2)
            pts.append(centre + radius * n)
    return np.asarray(pts)


# ----------------------------------------------------------------------------------------------
# the wall
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Wall:
    """The wall pattern, in reference-image coordinates q (the image at focal f0).

    A frame with focal f sees q = (p - c) f0 / f + c at pixel p (c the image centre), so every wall
    line is straight in every frame.
    """

    brick_h: float
    brick_w: float
    offset: tuple[float, float]
    mortar_hw: float
    long_lines: np.ndarray  # (M, 4) endpoints in q
    long_hw: float
    tints: np.ndarray  # (64, 64) brick brightness factors
    noise: np.ndarray  # (Hn, Wn, 3) float32 multiplicative texture over q in [-pad, W + pad]
    pad: float
    bricks: bool = True  # False: a plain wall, only the long lines
    colour: tuple[float, float, float] = (205.0, 178.0, 142.0)


def _make_wall(height: int, width: int, rng: np.random.Generator, pad: float, *,
               lines: np.ndarray | None = None, bricks: bool = True,
               brick_rows: float = 10.0, colour=(205.0, 178.0, 142.0)) -> _Wall:
    """The wall: `lines` (M, 4) long lines in reference-image coordinates (default: three fixed
    ones), `bricks` a brick pattern of `brick_rows` rows per frame height."""
    s = min(width, height) / 480.0
    brick_h = height / float(brick_rows)
    if lines is None:
        lines = np.array(
            [
                [0.04 * width, 0.93 * height, 0.96 * width, 0.12 * height],  # long diagonal
                [0.10 * width, 0.05 * height, 0.55 * width, 0.97 * height],  # steep diagonal
                [0.88 * width, -0.02 * height, 0.88 * width, 1.02 * height],  # vertical (door)
            ]
        )
    lines = np.asarray(lines, dtype=np.float64).reshape(-1, 4)
    hn, wn = int(height + 2 * pad), int(width + 2 * pad)
    low = rng.normal(0.0, [0.06, 0.06, 0.06], (max(2, hn // 40), max(2, wn // 40), 3))
    low = low * 0.35 + low.mean(axis=-1, keepdims=True) * 0.65  # mostly brightness, a little colour
    low = cv2.resize(low.astype(np.float32), (wn, hn), interpolation=cv2.INTER_CUBIC)
    grain = rng.normal(0.0, 0.03, (hn, wn, 1)).astype(np.float32)
    return _Wall(
        brick_h=brick_h,
        brick_w=2.0 * brick_h,
        offset=(float(rng.uniform(0, 2 * brick_h)), float(rng.uniform(0, brick_h))),
        mortar_hw=max(0.8, 1.0 * s),
        long_lines=lines,
        long_hw=max(0.8, 1.4 * s),
        tints=rng.uniform(0.85, 1.12, (64, 64)).astype(np.float32),
        noise=1.0 + low + grain,
        pad=pad,
        bricks=bool(bricks),
        colour=tuple(float(c) for c in colour),
    )


def _coverage(dist_px: np.ndarray, half_width: float) -> np.ndarray:
    """Box-filtered coverage of a line of half-width hw at distance d (px): clip(hw + 1/2 - |d|, 0, 1)."""
    return np.minimum(np.maximum(half_width + 0.5 - np.abs(dist_px), 0.0), 1.0)


def _render_wall(wall: _Wall, height: int, width: int, zoom: float) -> np.ndarray:
    """The wall seen with focal f = zoom f0: RGB float32 (H, W, 3) in [0, 255].

    Pixel centre p sees q = (p - c) / zoom + c. Brick rows: v = (q_y - oy) / brick_h, row floor(v);
    joints of row r at u = (q_x - ox) / brick_w - (r mod 2) / 2 integer. The horizontal mortar
    depends on y only and the joints on x and the row's parity, so both are built from 1-D tables.
    """
    cx, cy = width / 2.0, height / 2.0
    qx = ((np.arange(width, dtype=np.float64) + 0.5) - cx) / zoom + cx
    qy = ((np.arange(height, dtype=np.float64) + 0.5) - cy) / zoom + cy
    ox, oy = wall.offset
    v = (qy - oy) / wall.brick_h
    row = np.floor(v)
    cov_h = _coverage((0.5 - np.abs(v - row - 0.5)) * wall.brick_h * zoom, wall.mortar_hw)
    parity = row.astype(np.int64) % 2
    cov_v = np.empty((2, width))
    col_id = np.empty((2, width), np.int64)
    for par in (0, 1):
        u = (qx - ox) / wall.brick_w - 0.5 * par
        col = np.floor(u)
        cov_v[par] = _coverage((0.5 - np.abs(u - col - 0.5)) * wall.brick_w * zoom, wall.mortar_hw)
        col_id[par] = col.astype(np.int64) % 64
    brick = np.array(wall.colour, np.float32)
    if wall.bricks:
        mortar = np.maximum(cov_h[:, None], cov_v[parity]).astype(np.float32)
        tint = wall.tints[(row.astype(np.int64) % 64)[:, None], col_id[parity]]
        mortar_rgb = np.array([72.0, 64.0, 60.0], np.float32)
        img = tint[..., None] * brick
        img += (mortar_rgb - img) * mortar[..., None]
    else:
        img = np.broadcast_to(brick, (height, width, 3)).copy()
    line_rgb = np.array([35.0, 45.0, 95.0], np.float32)
    for x0, y0, x1, y1 in wall.long_lines:
        n = np.array([y0 - y1, x1 - x0]) / math.hypot(x1 - x0, y1 - y0)
        d = ((qx - x0) * (n[0] * zoom)).astype(np.float32)[None, :] + (
            (qy - y0) * (n[1] * zoom)
        ).astype(np.float32)[:, None]
        band = np.abs(d) < wall.long_hw + 0.5
        rows = np.flatnonzero(band.any(axis=1))
        if rows.size == 0:
            continue
        sub = img[rows[0] : rows[-1] + 1]
        cov = _coverage(d[rows[0] : rows[-1] + 1], wall.long_hw)[..., None]
        sub += (line_rgb - sub) * cov
    sx = np.float32(1.0 / zoom)
    mat = np.array([[sx, 0, (cx - cx / zoom) + wall.pad], [0, sx, (cy - cy / zoom) + wall.pad]], np.float32)
    # warpAffine with WARP_INVERSE_MAP samples noise at (p + 0.5 - c) / zoom + c + pad - 0.5 for
    # pixel index p; the offsets above use the pixel-centre convention of q exactly.
    mat[:, 2] += (0.5 / zoom - 0.5)
    tex = cv2.warpAffine(
        wall.noise, mat, (width, height), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REFLECT,
    )
    img *= tex
    return np.clip(img, 0, 255, out=img)


def _wall_segments_q(wall: _Wall, height: int, width: int, zoom: float) -> tuple[list, list]:
    """Wall lines in q coordinates: (short joints, long lines), each a list of (x0, y0, x1, y1).

    Long lines are the horizontal mortar lines spanning the visible q range and the long lines;
    short ones are the vertical joints between two mortar lines (none without bricks).
    """
    cx, cy = width / 2.0, height / 2.0
    qx0, qx1 = cx - cx / zoom, cx + cx / zoom
    qy0, qy1 = cy - cy / zoom, cy + cy / zoom
    ox, oy = wall.offset
    longs, shorts = [], []
    if not wall.bricks:
        return shorts, [tuple(seg) for seg in wall.long_lines]
    for k in range(int(math.floor((qy0 - oy) / wall.brick_h)), int(math.ceil((qy1 - oy) / wall.brick_h)) + 1):
        y = oy + k * wall.brick_h
        if qy0 < y < qy1:
            longs.append((qx0, y, qx1, y))
        ya, yb = y, y + wall.brick_h
        shift = 0.5 * (k % 2)
        m0 = int(math.floor((qx0 - ox) / wall.brick_w - shift)) - 1
        m1 = int(math.ceil((qx1 - ox) / wall.brick_w - shift)) + 1
        for m in range(m0, m1 + 1):
            x = ox + (m + shift) * wall.brick_w
            if qx0 < x < qx1:
                shorts.append((x, max(ya, qy0), x, min(yb, qy1)))
    longs.extend(tuple(seg) for seg in wall.long_lines)
    return shorts, longs


def _to_image(seg, zoom: float, height: int, width: int):
    cx, cy = width / 2.0, height / 2.0
    x0, y0, x1, y1 = seg
    return ((x0 - cx) * zoom + cx, (y0 - cy) * zoom + cy, (x1 - cx) * zoom + cx, (y1 - cy) * zoom + cy)


def _sample_segment(seg, spacing: float = 1.0) -> np.ndarray:
    x0, y0, x1, y1 = seg
    n = max(2, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / spacing)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return np.array([x0, y0]) + t * np.array([x1 - x0, y1 - y0])


def _visible_pieces(seg, occluded: np.ndarray, min_length: float) -> list[tuple]:
    """Parts of an image segment not over `occluded` pixels, at least min_length px long."""
    pts = _sample_segment(seg, 0.5)
    h, w = occluded.shape
    j = np.clip(pts[:, 0].astype(np.intp), 0, w - 1)
    i = np.clip(pts[:, 1].astype(np.intp), 0, h - 1)
    keep = ~occluded[i, j]
    k = np.concatenate([[0], keep.astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(k))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):
        p, q = pts[a], pts[b - 1]
        if np.hypot(*(q - p)) >= min_length:
            out.append((p[0], p[1], q[0], q[1]))
    return out


# ----------------------------------------------------------------------------------------------
# heads
# ----------------------------------------------------------------------------------------------


def _render_head(
    img: np.ndarray, mask: np.ndarray, cover: np.ndarray, centre: np.ndarray, focal: float,
    tex: np.ndarray,
) -> None:
    """Ray-cast one textured, Lambert-shaded sphere into img (float32, in place) over its box.

    Per pixel ray d: the angle theta between d and C against the silhouette angle asin(R/|C|) gives
    a 1-px anti-aliased coverage; the hit t = (d.C - sqrt((d.C)^2 - |d|^2 (|C|^2 - R^2))) / |d|^2,
    normal n = (t d - C) / R, texture at longitude atan2(n.e1, n.a) and latitude asin(n.e2).
    `tex` (h, w, 3) float32 RGB covers longitudes +-80 deg and latitudes -75 .. +62 deg; None
    only marks the silhouette in mask and cover (img is left alone).
    """
    height, width = img.shape[:2]
    sil = sphere_silhouette(centre, HEAD_RADIUS, focal, height, width, 96)
    x0 = max(int(math.floor(sil[:, 0].min())) - 2, 0)
    x1 = min(int(math.ceil(sil[:, 0].max())) + 2, width)
    y0 = max(int(math.floor(sil[:, 1].min())) - 2, 0)
    y1 = min(int(math.ceil(sil[:, 1].max())) + 2, height)
    if x1 <= x0 or y1 <= y0:
        return
    xs = (np.arange(x0, x1) + 0.5 - width / 2.0) / focal
    ys = (np.arange(y0, y1) + 0.5 - height / 2.0) / focal
    dx, dy = np.meshgrid(xs, ys)
    d2 = dx * dx + dy * dy + 1.0
    dc = dx * centre[0] + dy * centre[1] + centre[2]
    c2 = float(centre @ centre)
    cos_t = np.clip(dc / np.sqrt(d2 * c2), -1.0, 1.0)
    theta = np.arccos(cos_t)
    theta_s = math.asin(HEAD_RADIUS / math.sqrt(c2))
    cos_axis = centre[2] / math.sqrt(c2)
    alpha = np.clip((theta_s - theta) * focal / cos_axis**2 + 0.5, 0.0, 1.0)
    if not np.any(alpha > 0):
        return
    if tex is None:  # geometry only: the silhouette
        mask[y0:y1, x0:x1] |= alpha >= 0.5
        cover[y0:y1, x0:x1] |= alpha > 0.0
        return
    disc = np.maximum(dc * dc - d2 * (c2 - HEAD_RADIUS**2), 0.0)
    t = (dc - np.sqrt(disc)) / d2
    nx = (t * dx - centre[0]) / HEAD_RADIUS
    ny = (t * dy - centre[1]) / HEAD_RADIUS
    nz = (t - centre[2]) / HEAD_RADIUS
    a, e1, e2 = _face_frame(centre)
    na = nx * a[0] + ny * a[1] + nz * a[2]
    n1 = nx * e1[0] + ny * e1[1] + nz * e1[2]
    n2 = nx * e2[0] + ny * e2[1] + nz * e2[2]
    lon = np.arctan2(n1, na)
    lat = np.arcsin(np.clip(n2, -1.0, 1.0))
    th, tw = tex.shape[:2]
    # The photo covers longitudes +-80 deg and latitudes -75 (hair) .. +62 deg (chin, neck).
    mu = (tw / 2.0 + lon * (tw / 2.0) / math.radians(80.0) - 0.5).astype(np.float32)
    mv = (0.55 * th + lat * (0.55 * th) / math.radians(75.0) - 0.5).astype(np.float32)
    col = cv2.remap(tex, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=HAIR.tolist())
    shade = 0.45 + 0.55 * np.maximum(nx * LIGHT[0] + ny * LIGHT[1] + nz * LIGHT[2], 0.0)
    col = col * shade[..., None].astype(np.float32)
    al = alpha[..., None].astype(np.float32)
    view = img[y0:y1, x0:x1]
    view += (col - view) * al
    mask[y0:y1, x0:x1] |= alpha >= 0.5
    cover[y0:y1, x0:x1] |= alpha > 0.0
