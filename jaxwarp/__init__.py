"""jaxwarp: correct face distortion in wide-angle videos with a JAX spatio-temporal mesh solver.

Implements "Correcting Face Distortion in Wide-Angle Videos" (Lai, Shih, Liang, Yang).

The names below are imported on first use: `import jaxwarp` (and the command line's `--help`)
does not load JAX or the ONNX runtime.
"""

from __future__ import annotations

import importlib

from . import projection
from ._config import PRESETS, Config, make_config

__version__ = "0.1.0"

# name -> the module that defines it (imported when the name is first used)
_LAZY = {
    "correct_video": "._api", "correct_image": "._api", "CorrectionResult": "._api",
    "Corrector": ".pipeline", "Corrected": ".pipeline", "FrameInfo": ".pipeline",
    "CorrectorStats": ".pipeline", "Observer": ".pipeline", "Progress": ".pipeline",
    "FrameInput": ".pipeline",
    "FrameData": ".energy", "frame_data": ".energy", "CompactFrame": ".energy",
    "compact_frame": ".energy",
    "solve_meshes": ".solve", "MeshSolver": ".solve", "Emitted": ".solve",
    "SolveResult": ".solve", "MODES": ".solve",
}

__all__ = [
    "Corrector", "Corrected", "FrameInput", "FrameInfo", "CorrectorStats", "Observer", "Progress",
    "correct_video", "correct_image", "CorrectionResult", "Config", "make_config", "PRESETS",
    "FrameData", "frame_data", "CompactFrame", "compact_frame", "solve_meshes", "MeshSolver",
    "Emitted", "SolveResult", "MODES",
    "projection",
]


_SUBMODULES = {"baselines", "cli", "debug", "energy", "metrics", "perception", "pipeline",
               "render", "solve", "synthetic", "testing", "video", "_api"}


def __getattr__(name: str):
    if name in _SUBMODULES:  # `jaxwarp.solve` after a bare `import jaxwarp`
        return importlib.import_module(f".{name}", __name__)
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxwarp' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # the next lookup does not come here
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
