"""Helpers for tests, benchmarks and the demo; nothing in the correction pipeline uses them.

- `tone_clip`: write a small clip (given frames or a moving gradient) with a sine-tone audio track.
- `render_clip` and friends: synthetic wide-angle clips with real face textures and their ground
  truth, for the perception tests (`_clips`).
- `assemble`, `paper_parameters`, `unflatten`: the energy assembled row by row as a SciPy sparse
  matrix, an independent float64 reference for the solver and the input of SciPy's LSMR (needs
  SciPy); `free_columns` and `direct_solve` for the exact border's constrained problem.
"""

from ._assemble import assemble, direct_solve, free_columns, paper_parameters, unflatten
from ._clips import (
    ClipTruth,
    FaceMotion,
    FaceTexture,
    Occluder,
    astronaut_face,
    lfw_face,
    line_background,
    perspective_to_stereographic,
    render_clip,
    stereographic_to_perspective,
    vary_face,
)
from ._media import tone_clip

__all__ = [
    "tone_clip", "assemble", "direct_solve", "free_columns", "paper_parameters", "unflatten",
    "ClipTruth", "FaceMotion",
    "FaceTexture", "Occluder", "astronaut_face", "lfw_face", "line_background",
    "perspective_to_stereographic", "render_clip", "stereographic_to_perspective", "vary_face",
]
