"""The held-out set of the scene suite: the scenes results are reported on, never tuned on.

Its own ranges (`RANGES`: inside the training set's, but drawn toward the hard end: wider FOVs,
two to five heads, faster, more of them entering or leaving, more zooms, more lines near the
heads, more dropped boxes and a noisier detector, other face textures) and its own seed space
(`SEED_SPACE`): scene i is drawn at random with `numpy.random.default_rng([SEED_SPACE, i])`.
Nothing that tunes a preset may import this module (bench/tune.py imports only
`jaxwarp.synthetic.training`; a test checks it).
"""

from __future__ import annotations

import numpy as np

from ._scene import Scene
from ._suite import Ranges, SceneSpec, draw_spec, render_spec

__all__ = ["RANGES", "SEED_SPACE", "COUNT", "spec", "specs", "scene"]

SEED_SPACE = 2002
COUNT = 8  # the scenes of the standard held-out set
RANGES = Ranges(
    fov=(96.0, 120.0),
    heads=(2, 5),
    size=(0.05, 0.26),  # 38 - 200 px across at 1024x768
    speed=(0.06, 0.3),  # 1.2 - 6 px a frame at 480 px high, 24 fps
    entering_p=0.45,
    leaving_p=0.35,
    zoom_p=0.6,
    zoom=(-0.15, 0.25),
    near_lines=(4, 8),
    far_lines=(2, 6),
    drop_p=0.6,
    box_jitter=0.015,
    textures=tuple(f"face:{k}" for k in range(10, 20)) + tuple(f"lfw:{i}" for i in range(50, 100)),
)


def spec(i: int) -> SceneSpec:
    """Held-out scene i (i >= 0)."""
    if int(i) != i or i < 0:
        raise ValueError(f"held-out scenes are numbered 0, 1, 2, ...; got {i!r}")
    return draw_spec(np.random.default_rng([SEED_SPACE, int(i)]), RANGES, f"held-out-{i}",
                     SEED_SPACE * 10**6 + int(i))


def specs(count: int = COUNT) -> list[SceneSpec]:
    """Held-out scenes 0 .. count - 1."""
    return [spec(i) for i in range(count)]


def scene(i: int, width: int = 640, height: int = 480, n_frames: int = 24, **kw) -> Scene:
    """Held-out scene i rendered (`render_spec`; detector-like boxes)."""
    return render_spec(spec(i), width, height, n_frames, **kw)
