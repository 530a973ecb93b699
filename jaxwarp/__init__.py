"""jaxwarp: correct face distortion in wide-angle videos with a JAX spatio-temporal mesh solver.

Implements "Correcting Face Distortion in Wide-Angle Videos" (Lai, Shih, Liang, Yang).
"""

from . import projection
from ._api import CorrectionResult, correct_image, correct_video
from ._config import PRESETS, Config, make_config
from .energy import FrameData, frame_data
from .solve import MODES, SolveResult, StreamingSolver, solve_meshes

__version__ = "0.1.0"

__all__ = [
    "correct_video", "correct_image", "CorrectionResult", "Config", "make_config", "PRESETS",
    "FrameData", "frame_data", "solve_meshes", "StreamingSolver", "SolveResult", "MODES",
    "projection",
]
