"""The randomised scene suite: scene specs drawn from parameter ranges, rendered at any size.

A `SceneSpec` holds everything about a scene in frame-relative units (positions as fractions of
the frame's width and height, sizes as fractions of its shorter side, line directions in
degrees), so that one spec renders "the same scene" at 640x480 or at 4K. `draw_spec` draws one
from a `Ranges` and a generator; `render_spec` renders it.

The two sets live in their own modules, each with its own ranges and its own seed space:
`jaxwarp.synthetic.training` (to tune on) and `jaxwarp.synthetic.held_out` (to report on). This
module knows neither.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..projection import focal_from_fov
from ._render import _make_wall
from ._scene import Scene, positions_from_paths, render_scene

__all__ = ["Ranges", "HeadSpec", "SceneSpec", "draw_spec", "render_spec", "PORTALS"]

# Where a head enters or leaves: the four edges and the four corners, as points on the frame's
# border in relative coordinates (edges: a position along them is drawn) and outward normals.
PORTALS = ("left", "right", "top", "bottom", "top-left", "top-right", "bottom-right",
           "bottom-left")


@dataclass(frozen=True)
class Ranges:
    """The distributions a set draws its scenes from (uniform over each range)."""

    fov: tuple[float, float] = (92.0, 116.0)  # diagonal degrees
    heads: tuple[int, int] = (1, 4)  # inclusive
    size: tuple[float, float] = (0.06, 0.24)  # head diameter / min(W, H)
    speed: tuple[float, float] = (0.05, 0.25)  # mean speed, frame heights per second
    entering_p: float = 0.4  # a head enters through an edge or corner ...
    leaving_p: float = 0.3  # ... or leaves through one (else it moves about inside the frame)
    zoom_p: float = 0.5  # probability of a digital zoom over the clip
    zoom: tuple[float, float] = (-0.12, 0.2)  # the focal ends at (1 + zoom) f0
    near_lines: tuple[int, int] = (3, 6)  # lines passing behind or beside a head
    near_offset: float = 2.5  # ... at up to this many head radii from its centre
    far_lines: tuple[int, int] = (2, 5)  # lines anywhere
    bricks_p: float = 0.6  # probability of a brick wall (else a plain one)
    brick_rows: tuple[float, float] = (7.0, 13.0)
    drop_p: float = 0.5  # probability that a head's box drops now and then
    drop_every: tuple[int, int] = (8, 16)  # about one gap per this many frames
    drop_len: tuple[int, int] = (1, 3)  # frames per gap
    box_jitter: float = 0.01  # detector box jitter, std in units of the head's size
    textures: tuple[str, ...] = ("face",)


@dataclass(frozen=True)
class HeadSpec:
    """One head: its texture, diameter (fraction of min(W, H)) and path.

    The centre (relative frame coordinates at the first focal) moves with `velocity` (frame
    heights per second on both axes) for the clip's duration D = (N - 1) / fps, with the ease
    e(u) = 3u^2 - 2u^3 or linearly in u = t / D: from `point` on (anchor "start") or so as to
    end at `point` (anchor "end"). `portal` is the edge or corner it enters or leaves by (""
    when it stays inside); `drops` (start fraction, frames) gaps in its detector box.
    """

    texture: str
    size: float
    point: tuple[float, float]
    velocity: tuple[float, float]
    anchor: str
    ease: bool
    portal: str
    drops: tuple[tuple[float, int], ...] = ()


@dataclass(frozen=True)
class SceneSpec:
    """A scene of the suite (see the module docstring); `seed` drives the wall's texture and
    the detector-box jitter, `name` says where it came from."""

    name: str
    seed: int
    fov: float
    zoom: float
    heads: tuple[HeadSpec, ...]
    lines: tuple[tuple[float, float, float], ...]  # (x, y) relative, direction in degrees
    bricks: bool
    brick_rows: float
    wall_colour: tuple[float, float, float]
    box_jitter: float
    meta: dict = field(default_factory=dict, compare=False)


def _portal_point(portal: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A point on the border (relative coords) and the outward direction there."""
    along = rng.uniform(0.15, 0.85)
    table = {
        "left": ((0.0, along), (-1.0, 0.0)), "right": ((1.0, along), (1.0, 0.0)),
        "top": ((along, 0.0), (0.0, -1.0)), "bottom": ((along, 1.0), (0.0, 1.0)),
        "top-left": ((0.0, 0.0), (-1.0, -1.0)), "top-right": ((1.0, 0.0), (1.0, -1.0)),
        "bottom-right": ((1.0, 1.0), (1.0, 1.0)), "bottom-left": ((0.0, 1.0), (-1.0, 1.0)),
    }
    p, d = table[portal]
    d = np.asarray(d) / np.linalg.norm(d)
    return np.asarray(p, dtype=np.float64), d


_ASPECT = 4.0 / 3.0  # the aspect the specs are drawn for (they render at any)


def _path(head: HeadSpec, n_frames: int, fps: float = 24.0, aspect: float = _ASPECT) -> np.ndarray:
    """Relative centre positions (N, 2) of a head over an N-frame clip."""
    u = np.linspace(0.0, 1.0, n_frames) if n_frames > 1 else np.zeros(1)
    e = 3 * u**2 - 2 * u**3 if head.ease else u
    travel = np.asarray(head.velocity) * (max(n_frames - 1, 0) / fps) * np.array([1 / aspect, 1])
    p = np.asarray(head.point)
    if head.anchor == "end":
        return p - (1 - e)[:, None] * travel
    return p + e[:, None] * travel


def _separated(heads: list[HeadSpec], aspect: float, samples: int = 25) -> bool:
    """Whether the heads stay clear of each other along their paths in a 48-frame clip."""
    if len(heads) < 2:
        return True
    paths = np.stack([_path(h, 48)[:: 48 // samples + 1] for h in heads], axis=1)  # relative
    pts = paths * np.array([aspect, 1.0])  # in units of the frame's height
    sizes = np.array([h.size for h in heads])
    for i in range(len(heads)):
        for j in range(i + 1, len(heads)):
            gap = np.linalg.norm(pts[:, i] - pts[:, j], axis=-1).min()
            if gap < 0.55 * (sizes[i] + sizes[j]) + 0.02:
                return False
    return True


def _draw_head(rng: np.random.Generator, r: Ranges, portal: str) -> HeadSpec:
    size = float(rng.uniform(*r.size))
    speed = float(rng.uniform(*r.speed))
    kind = rng.uniform()
    if kind < r.entering_p + r.leaving_p:
        border, out = _portal_point(portal, rng)
        # just outside the frame, by 0.2 to 0.6 of a head's diameter, heading for the inside
        point = border + out * size * rng.uniform(0.2, 0.6) * np.array([1 / _ASPECT, 1.0])
        goal = np.array([rng.uniform(0.25, 0.75), rng.uniform(0.25, 0.75)])
        d = (goal - point) * np.array([_ASPECT, 1.0])
        d /= np.linalg.norm(d)
        if kind < r.entering_p:
            anchor, velocity = "start", speed * d
        else:
            anchor, velocity = "end", -speed * d
    else:
        portal = ""
        point = np.array([rng.uniform(0.15, 0.85), rng.uniform(0.15, 0.85)])
        angle = rng.uniform(0.0, 2 * math.pi)
        anchor, velocity = "start", speed * np.array([math.cos(angle), math.sin(angle)])
    drops: list[tuple[float, int]] = []
    if rng.uniform() < r.drop_p:
        every = int(rng.integers(r.drop_every[0], r.drop_every[1] + 1))
        t = rng.uniform(0.05, 0.1)
        while t < 0.92:
            drops.append((float(t), int(rng.integers(r.drop_len[0], r.drop_len[1] + 1))))
            t += every * rng.uniform(0.7, 1.3) / 48.0  # `every` frames of a 48-frame clip
    return HeadSpec(texture=str(rng.choice(r.textures)), size=size,
                    point=(float(point[0]), float(point[1])),
                    velocity=(float(velocity[0]), float(velocity[1])), anchor=anchor,
                    ease=bool(rng.integers(0, 2)), portal=portal, drops=tuple(drops))


_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def draw_spec(rng: np.random.Generator, r: Ranges, name: str, seed: int,
              stratum: int | None = None) -> SceneSpec:
    """A random `SceneSpec` from the ranges `r` (all randomness from `rng`).

    With `stratum` i the FOV and the head count are spread over their ranges instead of drawn:
    fov = lo + (hi - lo) frac(1/2 + i g) with g the golden ratio's fraction, heads cycling
    through lo .. hi, so that a small set covers both (the rest is drawn as before).
    """
    fov = float(rng.uniform(*r.fov))
    zoom = float(rng.uniform(*r.zoom)) if rng.uniform() < r.zoom_p else 0.0
    count = int(rng.integers(r.heads[0], r.heads[1] + 1))
    if stratum is not None:
        fov = r.fov[0] + (r.fov[1] - r.fov[0]) * ((0.5 + stratum * _GOLDEN) % 1.0)
        count = r.heads[0] + stratum % (r.heads[1] - r.heads[0] + 1)
    heads: list[HeadSpec] = []
    portals = list(rng.permutation(PORTALS))
    for _ in range(count):
        for _attempt in range(50):
            head = _draw_head(rng, r, str(portals[len(heads) % len(portals)]))
            if _separated(heads + [head], _ASPECT):
                heads.append(head)
                break
    lines: list[tuple[float, float, float]] = []
    for _ in range(int(rng.integers(r.near_lines[0], r.near_lines[1] + 1))):
        if not heads:
            break
        h = heads[int(rng.integers(0, len(heads)))]
        c = _path(h, 48)[int(rng.integers(0, 48))]
        angle = float(rng.uniform(0.0, 180.0))
        off = rng.uniform(-r.near_offset, r.near_offset) * 0.5 * h.size  # in units of H
        n = np.array([-math.sin(math.radians(angle)), math.cos(math.radians(angle))])
        p = c + off * n * np.array([1 / _ASPECT, 1.0])  # relative coords
        lines.append((float(p[0]), float(p[1]), angle))
    for _ in range(int(rng.integers(r.far_lines[0], r.far_lines[1] + 1))):
        lines.append((float(rng.uniform(0.05, 0.95)), float(rng.uniform(0.05, 0.95)),
                      float(rng.uniform(0.0, 180.0))))
    bricks = bool(rng.uniform() < r.bricks_p)
    colour = tuple(float(c) for c in rng.uniform([150, 130, 100], [225, 205, 185]))
    return SceneSpec(name=name, seed=int(seed), fov=fov, zoom=zoom, heads=tuple(heads),
                     lines=tuple(lines), bricks=bricks,
                     brick_rows=float(rng.uniform(*r.brick_rows)), wall_colour=colour,
                     box_jitter=float(r.box_jitter))


def _dropped(spec: SceneSpec, n_frames: int) -> np.ndarray:
    out = np.zeros((n_frames, len(spec.heads)), bool)
    for k, h in enumerate(spec.heads):
        for start, length in h.drops:
            s = int(round(start * n_frames))
            if 1 <= s < n_frames - 1:
                out[s:min(s + length, n_frames - 1), k] = True
    return out


def render_spec(spec: SceneSpec, width: int = 640, height: int = 480, n_frames: int = 48, *,
                pixels: bool = True, boxes: str = "detector", fps: float = 24.0) -> Scene:
    """Render a `SceneSpec` at width x height over n_frames (see `render_scene`)."""
    f0 = focal_from_fov(spec.fov, height, width)
    zooms = 1.0 + spec.zoom * (np.linspace(0.0, 1.0, n_frames) if n_frames > 1 else np.zeros(1))
    diag = math.hypot(width, height)
    segs = []
    for x, y, angle in spec.lines:
        p = np.array([x * width, y * height])
        d = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
        segs.append([*(p - 2 * diag * d), *(p + 2 * diag * d)])
    rng = np.random.default_rng([31337, spec.seed])
    wall = _make_wall(height, width, rng, pad=0.1 * max(width, height) + 4.0,
                      lines=np.asarray(segs, dtype=np.float64).reshape(-1, 4), bricks=spec.bricks,
                      brick_rows=spec.brick_rows, colour=spec.wall_colour)
    scale = min(width, height)
    if spec.heads:
        paths = np.stack([_path(h, n_frames, fps, width / height) for h in spec.heads],
                         axis=1) * [width, height]
        sizes = np.array([h.size for h in spec.heads]) * scale
    else:
        paths, sizes = np.zeros((n_frames, 0, 2)), np.zeros(0)
    pos = positions_from_paths(paths, sizes, f0, height, width)
    return render_scene(width, height, f0 * zooms, wall, pos,
                        textures=[h.texture for h in spec.heads], dropped=_dropped(spec, n_frames),
                        boxes=boxes, box_jitter=spec.box_jitter, zoom=spec.zoom != 0.0,
                        pixels=pixels, seed=spec.seed, fps=fps, name=spec.name)
