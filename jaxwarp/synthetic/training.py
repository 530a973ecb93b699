"""The training set of the scene suite: the scenes presets are tuned on.

Its own ranges (`RANGES`, the whole envelope the suite covers) and its own seed space
(`SEED_SPACE`): scene i is drawn with `numpy.random.default_rng([SEED_SPACE, i])`, its FOV and
head count stratified over their ranges (`draw_spec`), so that a small set covers them. The
held-out set (`jaxwarp.synthetic.held_out`) uses other ranges and another seed space; code that
tunes imports this module and not that one.
"""

from __future__ import annotations

import numpy as np

from ._scene import Scene
from ._suite import Ranges, SceneSpec, draw_spec, render_spec

__all__ = ["RANGES", "SEED_SPACE", "COUNT", "spec", "specs", "scene"]

SEED_SPACE = 1001
COUNT = 8  # the scenes of the standard training set (bench/tune.py tunes on them)
RANGES = Ranges(
    fov=(90.0, 120.0),
    heads=(1, 5),
    size=(0.05, 0.26),  # 38 - 200 px across at 1024x768
    speed=(0.03, 0.3),  # 0.6 - 6 px a frame at 480 px high, 24 fps
    zoom_p=0.5,
    zoom=(-0.15, 0.25),
    near_lines=(3, 8),
    far_lines=(2, 6),
    drop_p=0.5,
    box_jitter=0.01,
    textures=("face", *(f"face:{k}" for k in range(1, 10)), *(f"lfw:{i}" for i in range(50))),
)


def spec(i: int) -> SceneSpec:
    """Training scene i (i >= 0)."""
    if int(i) != i or i < 0:
        raise ValueError(f"training scenes are numbered 0, 1, 2, ...; got {i!r}")
    return draw_spec(np.random.default_rng([SEED_SPACE, int(i)]), RANGES, f"training-{i}",
                     SEED_SPACE * 10**6 + int(i), stratum=int(i))


def specs(count: int = COUNT) -> list[SceneSpec]:
    """Training scenes 0 .. count - 1."""
    return [spec(i) for i in range(count)]


def scene(i: int, width: int = 640, height: int = 480, n_frames: int = 24, **kw) -> Scene:
    """Training scene i rendered (`render_spec`; detector-like boxes)."""
    return render_spec(spec(i), width, height, n_frames, **kw)
