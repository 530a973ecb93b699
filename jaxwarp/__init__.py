"""jaxwarp: correct face distortion in wide-angle videos with a JAX spatio-temporal mesh solver.

Implements "Correcting Face Distortion in Wide-Angle Videos" (Lai, Shih, Liang, Yang).
"""

from . import projection
from ._api import CorrectionResult, correct_image, correct_video
from ._config import PRESETS, Config, make_config
from .energy import CompactFrame, FrameData, compact_frame, frame_data
from .solve import MODES, Segment, SolveResult, StreamingSolver, full_segments, solve_meshes

__version__ = "0.1.0"

__all__ = [
    "correct_video", "correct_image", "CorrectionResult", "Config", "make_config", "PRESETS",
    "FrameData", "frame_data", "CompactFrame", "compact_frame", "solve_meshes", "full_segments",
    "Segment", "StreamingSolver", "SolveResult", "MODES",
    "projection",
]
